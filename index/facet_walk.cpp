#include "facet_walk.hpp"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <mutex>
#include <optional>
#include <span>

#if defined(__SSE__)
#include <immintrin.h>
#endif

#include "active_set_table.hpp"
#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/index/parallel.hpp"
#include "nearest_point.hpp"

namespace flatmpc::index {

int region_beyond_facet(const Region& r, int i, const Locator& point_query) {
  return region_beyond_facet(r, i, point_query, 0.5 * (r.lower + r.upper));
}

int region_beyond_facet(const Region& r, int i, const Locator& point_query,
                        const StateVector& toward) {
  const std::optional<StateVector> beyond = internal::point_beyond_facet(r, i, toward);
  return beyond ? point_query.locate(*beyond, -1, nullptr) : -1;
}

namespace internal {

std::optional<StateVector> point_beyond_facet(const Region& r, int i, const StateVector& toward) {
  const Eigen::Index rows = r.H.rows();
  Eigen::MatrixXd G(rows + 1, kStateDim);
  Eigen::VectorXd b(rows + 1);
  G.topRows(rows) = r.H;
  b.head(rows) = r.h;
  G.row(rows) = -r.H.row(i);
  b(rows) = -r.h(i) + 1e-9;
  const NearestPoint on_facet = nearest_point(G, b, toward);
  if (on_facet.outcome != QpOutcome::kOptimal) return std::nullopt;
  return StateVector(on_facet.point + 1e-6 * r.H.row(i).transpose());
}

namespace {

// Whether any of four lanes' comparisons holds (one movemask on x86).
bool any(const std::int32_t __attribute__((vector_size(16))) mask) {
#if defined(__SSE__)
  return _mm_movemask_ps(reinterpret_cast<__m128>(mask)) != 0;
#else
  return (mask[0] | mask[1] | mask[2] | mask[3]) != 0;
#endif
}

// Region ids by active set (the QP's answers are looked up in it).
class ActiveSetIndex {
 public:
  explicit ActiveSetIndex(const ExplicitMpc& mpc)
      : mpc_(mpc),
        rows_(static_cast<int>(mpc.mpqp().G.rows())),
        table_(rows_, static_cast<std::size_t>(mpc.num_regions())) {
    for (int id = 0; id < mpc.num_regions(); ++id)
      table_.insert(table_.key(mpc.region(id).active), id, [](int) { return false; });
  }
  int find(const std::vector<int>& active) const {
    if (!std::all_of(active.begin(), active.end(), [&](int j) { return j >= 0 && j < rows_; }))
      return -1;
    return table_.find(table_.key(active), [&](int id) {
      const std::span<const int> a = mpc_.region(id).active;
      return std::equal(a.begin(), a.end(), active.begin(), active.end());
    });
  }

 private:
  const ExplicitMpc& mpc_;
  int rows_;
  ActiveSetTable table_;
};

// The region holding x for the walk's table, found faster than by an R-tree
// query (whose candidates near the feasible set's boundary made it 13 us, a
// third of a load): the online QP at x names the optimal active set, and
// the region with that active set holds x. A QP infeasible at x means no
// region beyond (the facet bounds the feasible set; the R-tree, by its
// tolerance, sometimes named a region whose facet x is just outside, which
// a walk cannot use either: it only stops where x lies strictly inside).
// Where the active set names no region or the region does not hold x
// strictly (degenerate points), point_query decides. The QP starts from the
// active set of the region x lies just beyond, one row away from the answer
// at most facets: 3.6 iterations instead of 10.4 (1.7 us instead of 3.7 us
// on the paper's store, infeasible points included). One per thread: the
// solver has a workspace.
class RegionAt {
 public:
  RegionAt(const ExplicitMpc& mpc, const ActiveSetIndex& by_active, const Locator& point_query)
      : mpc_(mpc), by_active_(by_active), point_query_(point_query) {
    auto online = OnlineMpc::create(mpc.problem());
    if (online) online_.emplace(std::move(online).value());
  }
  int locate(const StateVector& x, std::span<const int> warm_start) {
    if (!online_) return point_query_.locate(x, -1, nullptr);
    if (online_->evaluate(x, 0.0, LookupMode::kStrict, &answer_, warm_start) != EvalStatus::kOk)
      return -1;
    const int id = by_active_.find(online_->solver().active_set());
    if (id >= 0 && mpc_.region(id).violation(x) < 0.0) return id;
    return point_query_.locate(x, -1, nullptr);
  }

 private:
  const ExplicitMpc& mpc_;
  const ActiveSetIndex& by_active_;
  const Locator& point_query_;
  std::optional<OnlineMpc> online_;
  Control answer_;
};

}  // namespace

FacetWalk::FacetWalk(const ExplicitMpc& mpc, const Locator& point_query) : mpc_(mpc) {
  // Across each facet, the builder's move rule's neighbour; where the rule
  // found none (the neighbour's active set differs by more than one row, or
  // the facet bounds the feasible set or X), the region just beyond the
  // facet, found by a point query.
  const int m = static_cast<int>(mpc.mpqp().G.rows());
  const int n = mpc.num_regions();
  // The table is sized first and each region's blocks written in place (a
  // growing table had copied itself: 190 MB at Np = 5, twice over).
  first_.assign(static_cast<std::size_t>(n) + 1, 0);
  for (int id = 0; id < n; ++id)
    first_[id + 1] = first_[id] + (static_cast<std::int32_t>(mpc.region(id).H.rows()) + 3) / 4;
  blocks_.resize(static_cast<std::size_t>(first_[n]));
  const ActiveSetIndex by_active(mpc);
  // The point queries are most of the build: split over the cores.
  std::atomic<int> counter{0};
  std::mutex bound_lock;
  run_on_threads(n < 1024 ? 1 : std::min(8, resolve_threads(0)), [&](bool) {
    RegionAt region_at(mpc, by_active, point_query);
    float h_bound = 0.0f;
    for (int id; (id = counter.fetch_add(64)) < n;) {
      for (int k = id; k < std::min(n, id + 64); ++k) {
        const Region r = mpc.region(k);
        const StateVector centre = 0.5 * (r.lower + r.upper);
        const Eigen::Index rows = r.H.rows();
        for (Eigen::Index i = 0; i < rows; ++i) {
          int across = r.facet_neighbor[i];
          if (across < 0 && r.facets[i] < m) {
            const auto beyond = point_beyond_facet(r, static_cast<int>(i), centre);
            across = beyond ? region_at.locate(*beyond, r.active) : -1;
          }
          // A region's last block is padded with copies of its last row,
          // which change neither the most violated row nor the one crossed.
          Block& block = blocks_[static_cast<std::size_t>(first_[k] + i / 4)];
          for (int lane = static_cast<int>(i % 4); lane < (i + 1 == rows ? 4 : i % 4 + 1); ++lane) {
            for (int d = 0; d < kStateDim; ++d) block.a[d][lane] = static_cast<float>(r.H(i, d));
            block.b[lane] = static_cast<float>(r.h(i));
            block.next[lane] = across;
          }
          h_bound = std::max(h_bound, std::abs(static_cast<float>(r.h(i))));
        }
      }
    }
    const std::lock_guard<std::mutex> hold(bound_lock);
    h_bound_ = std::max(h_bound_, h_bound);
  });
}

FacetWalk::Query FacetWalk::query(const StateVector& x) const {
  Query q(x, static_cast<float>(kFloatSlack * (1.0 + x.lpNorm<1>() + h_bound_)));
  for (int d = 0; d < kStateDim; ++d) {
    const float v = static_cast<float>(x(d));
    q.lanes[d] = Lanes{v, v, v, v};
  }
  return q;
}

std::uint32_t FacetWalk::rows_of(int region) const {
  if (region < 0 || region + 1 >= static_cast<int>(first_.size())) return kNoRows;
  const std::int32_t first = first_[region], count = first_[region + 1] - first;
  if (first >= (1 << 24) || count <= 0 || count > 255) return kNoRows;
  return static_cast<std::uint32_t>(first) << 8 | static_cast<std::uint32_t>(count);
}

template <bool kStopBeyond>
FacetWalk::Probe FacetWalk::test(const Query& q, int at, int begin, int end) const {
  // The most violated row, and the most violated one with a region behind
  // it: a facet on the boundary of the feasible set is no way on when x
  // lies inside (the feasible set is convex). The rows' maximum is kept in
  // lanes, and a block's rows are looked at one by one only where one of
  // them exceeds the most violated row so far (never, in a region that
  // holds x: the walk's last test, and the hub's at most states).
  Probe p;
  const Lanes* xs = q.lanes;
  Lanes top = Lanes{-INFINITY, -INFINITY, -INFINITY, -INFINITY};
  for (int k = begin; k < end; ++k) {
    const Block& blk = blocks_[k];
    const Lanes s = blk.a[0] * xs[0] + blk.a[1] * xs[1] + blk.a[2] * xs[2] + blk.a[3] * xs[3] +
                    blk.a[4] * xs[4] + blk.a[5] * xs[5] - blk.b;
    top = s > top ? s : top;
    if (!any(s > p.violation)) continue;
    if constexpr (kStopBeyond) {
      if (any(s > q.slack)) return {.complete = false};
    }
    for (int lane = 0; lane < 4; ++lane) {
      const float v = s[lane];
      if (v > p.violation && blk.next[lane] >= 0) {
        p.violation = v;
        p.next = blk.next[lane];
        p.row = 4 * (k - begin) + lane;
      }
    }
  }
  const float worst = std::max(std::max(top[0], top[1]), std::max(top[2], top[3]));
  // Inside exactly: the answer, unless a lower-id region holds x too (x on a
  // shared facet), which the caller's cold locator settles.
  p.inside = worst < -q.slack || (worst <= q.slack && mpc_.region(at).violation(q.x) < 0.0);
  return p;
}

FacetWalk::Probe FacetWalk::probe(const Query& q, int region) const {
  if (region < 0 || region + 1 >= static_cast<int>(first_.size())) return {};
  return test(q, region);
}

FacetWalk::Probe FacetWalk::probe_holds(const Query& q, int region) const {
  if (region < 0 || region + 1 >= static_cast<int>(first_.size())) return {};
  return test<true>(q, region);
}

int FacetWalk::walk(const Query& q, int start, LocateStats* stats, int* ended,
                    std::uint32_t start_rows) const {
  assert(start_rows == kNoRows || start_rows == rows_of(start));
  const int n = static_cast<int>(first_.size()) - 1;
  if (ended) *ended = -1;
  int at = start;
  // A step depends on x and the region only, so a region met again is a
  // loop the walk would go round until its steps ran out: found by Brent's
  // rule (compare with a mark set at steps 1, 2, 4, 8, ...), within twice
  // the loop's length, at no cost per step worth counting. Of the paper
  // store's 20,125 region centres, 391 walks looped and spent all 32 steps
  // before the fallback answered.
  int mark = -1;
  for (int step = 0, power = 1, since = 0; at >= 0 && at < n && step < kMaxSteps; ++step) {
    if (stats) ++stats->candidates;
    // The first test reads start's rows from the caller's word, if any.
    const Probe p =
        step == 0 && start_rows != kNoRows
            ? test(q, at, static_cast<int>(start_rows >> 8),
                   static_cast<int>(start_rows >> 8) + static_cast<int>(start_rows & 255))
            : test(q, at);
    if (p.inside) return at;
    if (ended) *ended = at;
    if (p.next < 0 || p.next == mark) return -1;
    if (++since == power) {
      mark = at;
      power *= 2;
      since = 0;
    }
    at = p.next;
    if (stats) ++stats->walk_steps;
  }
  return -1;
}

std::size_t FacetWalk::memory_bytes() const {
  return blocks_.size() * sizeof(Block) + first_.size() * sizeof(std::int32_t);
}

}  // namespace internal
}  // namespace flatmpc::index
