#include "flatmpc/index/region_table.hpp"

#include <algorithm>
#include <string>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "active_set_table.hpp"
#include "flatmpc/index/move_rule.hpp"
#include "flatmpc/index/parallel.hpp"
#include "region_choice.hpp"

namespace flatmpc::index {
namespace {

// Unit half-spaces within this of each other (row and right-hand side) are
// one hyperplane.
constexpr double kSameHyperplane = 1e-7;

using Rows = Eigen::Map<const RowMatrixX>;

// Where the loaded regions' rows lie in rows_: region k's H (row-major) and
// then h start at double (p + 1) * first[k].
struct RowLayout {
  int p = 0;
  std::vector<std::size_t> first;  // size regions + 1
  Rows H(const double* rows, int k) const {
    return {rows + static_cast<std::size_t>(p + 1) * first[k], count(k), p};
  }
  Eigen::Map<const Eigen::VectorXd> h(const double* rows, int k) const {
    return {rows + static_cast<std::size_t>(p + 1) * first[k] +
                static_cast<std::size_t>(p) * static_cast<std::size_t>(count(k)),
            count(k)};
  }
  Eigen::Index count(int k) const { return static_cast<Eigen::Index>(first[k + 1] - first[k]); }
};

bool has_reversed_row(const Rows& H, const Eigen::Map<const Eigen::VectorXd>& h,
                      const Eigen::Ref<const ParamRow>& a, double b) {
  for (Eigen::Index k = 0; k < H.rows(); ++k) {
    if ((H.row(k) + a).cwiseAbs().maxCoeff() <= kSameHyperplane &&
        std::abs(h(k) + b) <= kSameHyperplane)
      return true;
  }
  return false;
}

// One region's half-spaces and law record from its active set, written in
// place (rows: its H then h; record: the table's LawLayout); an error
// message, or empty.
std::string rebuild_region(const MpqpMaps& maps, const LawLayout& layout, const StoredRegion& s,
                           double* rows, double* record) {
  const int candidate_rows = maps.num_candidate_rows();
  if (s.lower.size() != layout.p || s.upper.size() != layout.p) {
    return "a region's box has the wrong dimension";
  }
  const auto law = maps.law(s.active, std::span<const int>(s.facets));
  if (!law) return "a region's active set is linearly dependent";
  const auto m = static_cast<Eigen::Index>(s.facets.size());
  Eigen::Map<RowMatrixX> H(rows, m, layout.p);
  Eigen::Map<Eigen::VectorXd> h(rows + layout.p * m, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const int id = s.facets[static_cast<std::size_t>(i)];
    if (id >= candidate_rows || law->constant[id]) {
      return "a region refers to a half-space it does not have";
    }
    H.row(i) = law->rows.row(id);
    h(i) = law->rhs(id);
  }
  layout.write(*law, record);
  return {};
}

void release_free_heap() {
#ifdef __GLIBC__
  malloc_trim(0);
#endif
}

// The neighbours found while a table is built.
struct FoundNeighbors {
  std::vector<int> facet_neighbor;          // per row, in the order of the regions' rows
  std::vector<std::vector<int>> of_region;  // sorted, symmetric
};

// Neighbours by the builder's rule: across a facet of row j lies the region
// whose active set differs by j (or by j swapped for a dependent row). Each
// region's search only reads (split over the cores); the lists are then
// made symmetric.
Result<FoundNeighbors> find_neighbors(const std::vector<StoredRegion>& stored,
                                      const RowLayout& layout, const double* rows, int m) {
  using internal::ActiveSetTable;
  const int n = static_cast<int>(stored.size());
  ActiveSetTable by_active(m, stored.size());
  std::vector<std::uint64_t> keys(stored.size());
  for (int id = 0; id < n; ++id) {
    const std::vector<int>& a = stored[id].active;
    keys[id] = by_active.key(a);
    if (by_active.insert(keys[id], id, [&](int other) { return stored[other].active == a; }) >= 0)
      return make_error(ErrorCode::kCorrupt, "two regions share an active set");
  }
  FoundNeighbors out;
  out.facet_neighbor.assign(layout.first[n], -1);
  // Per region first the regions its own rule names, then (below) those
  // whose rule names it.
  std::vector<std::vector<int>>& found = out.of_region;
  found.resize(n);
  auto search = [&](int id) {
    const StoredRegion& r = stored[id];
    const auto H = layout.H(rows, id);
    const auto h = layout.h(rows, id);
    int* across = out.facet_neighbor.data() + layout.first[id];
    for (size_t fi = 0; fi < r.facets.size(); ++fi) {
      const int j = r.facets[fi];
      if (j >= m) continue;
      const auto i = static_cast<Eigen::Index>(fi);
      // The region whose active set is r's with j toggled and drop dropped.
      auto add = [&](std::uint64_t key, int drop) {
        const int f = by_active.find(key, [&](int other) {
          return internal::is_moved_set(stored[other].active, r.active, j, drop);
        });
        if (f < 0) return;
        found[id].push_back(f);
        // Of the sets the rule names (a full-rank set swaps the added row
        // for each active one in turn), the region across is the one with
        // this facet's hyperplane reversed among its own.
        if (across[fi] < 0 &&
            has_reversed_row(layout.H(rows, f), layout.h(rows, f), H.row(i), h(i)))
          across[fi] = f;
      };
      const std::uint64_t toggled = by_active.flip(keys[id], j);
      for_each_moved_set(r.active, j, [&](int drop) {
        add(drop < 0 ? toggled : by_active.flip(toggled, drop), drop);
        return false;  // every set the rule names is a neighbour
      });
    }
  };
  parallel_for(0, stored.size(), 64, [&](std::size_t k) { search(static_cast<int>(k)); });
  // Made symmetric: each list sized first (its own finds and the finds
  // naming it), then sorted and deduplicated over the cores.
  std::vector<std::uint32_t> own(n), total(n);
  for (int id = 0; id < n; ++id) {
    own[id] = static_cast<std::uint32_t>(found[id].size());
    total[id] += own[id];
    for (int f : found[id]) ++total[f];
  }
  for (int id = 0; id < n; ++id) found[id].reserve(total[id]);
  for (int id = 0; id < n; ++id) {
    for (std::uint32_t k = 0; k < own[id]; ++k) found[found[id][k]].push_back(id);
  }
  parallel_for(0, stored.size(), 256, [&](std::size_t k) {
    std::vector<int>& v = found[k];
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  });
  return out;
}

}  // namespace

void LawLayout::write(const ActiveSetLaw& law, double* record) const {
  Eigen::Map<Eigen::MatrixXd>(record + F(), k, p) = law.Fz.topRows(k);
  Eigen::Map<Eigen::VectorXd>(record + mu(), k) = law.fz.head(k);
  Eigen::Map<Eigen::VectorXd>(record + alpha(), p) = law.alpha;
  double* g = record + gamma();
  for (int i = 0; i < p; ++i) {
    for (int j = i; j < p; ++j) *g++ = (i == j ? 1.0 : 2.0) * law.gamma(i, j);
  }
  record[beta()] = law.beta;
  if (size() > beta() + 1) record[size() - 1] = 0.0;  // padding, to keep records 16-byte aligned
}

// Fills a table's arrays from the stored regions.
struct RegionTable::Loader {
  RegionTable& t;

  Status rebuild(const std::vector<StoredRegion>& stored, const RowLayout& layout) {
    std::vector<std::string> errors(stored.size());
    const auto size = static_cast<std::size_t>(t.law_.size());
    parallel_for(0, stored.size(), 64, [&](std::size_t k) {
      errors[k] =
          rebuild_region(t.maps_, t.law_, stored[k],
                         t.rows_.data() + static_cast<std::size_t>(t.law_.p + 1) * layout.first[k],
                         t.laws_.data() + k * size);
    });
    for (const std::string& e : errors) {
      if (!e.empty()) return make_error(ErrorCode::kCorrupt, e);
    }
    return Ok{};
  }

  // Copies the regions' ids into ints_ and their boxes into boxes_ (rows_
  // and laws_ are filled by then); empties stored and the neighbour lists
  // as it goes.
  void make_views(std::vector<StoredRegion>& stored, const std::vector<std::size_t>& row_first,
                  FoundNeighbors& neighbors) {
    const std::size_t n = stored.size();
    const auto p = static_cast<std::size_t>(t.law_.p);
    t.slots_.resize(n);
    std::size_t n_ints = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const StoredRegion& d = stored[k];
      const std::size_t around = neighbors.of_region[k].size();
      t.slots_[k] = {static_cast<std::uint32_t>(row_first[k]), static_cast<std::uint32_t>(n_ints),
                     static_cast<std::uint16_t>(d.facets.size()),
                     static_cast<std::uint16_t>(d.active.size()),
                     static_cast<std::uint32_t>(around)};
      n_ints += d.active.size() + 2 * d.facets.size() + around;
    }
    t.ints_.resize(n_ints);
    t.boxes_.resize(2 * p * n);
    // Each region's ids in the order view() reads them, so they lie
    // together; the loaded copies go as the arrays fill, in batches after
    // which the heap is trimmed (small blocks freed in the middle of the
    // heap stay resident until glibc is asked: at Np = 5 that had been
    // 140 MB of the peak).
    auto fill = [&](std::size_t k) {
      StoredRegion& d = stored[k];
      std::vector<int>& around = neighbors.of_region[k];
      int* out = t.ints_.data() + t.slots_[k].ints;
      out = std::copy(d.active.begin(), d.active.end(), out);
      out = std::copy(d.facets.begin(), d.facets.end(), out);
      out = std::copy(around.begin(), around.end(), out);
      const int* across = neighbors.facet_neighbor.data() + row_first[k];
      std::copy(across, across + d.facets.size(), out);
      double* box = t.boxes_.data() + 2 * p * k;
      std::copy(d.lower.data(), d.lower.data() + p, box);
      std::copy(d.upper.data(), d.upper.data() + p, box + p);
      d = StoredRegion{};
      around = std::vector<int>{};
    };
    constexpr std::size_t kBatch = 65536;
    for (std::size_t first = 0; first < n; first += kBatch) {
      parallel_for(first, std::min(n, first + kBatch), 64, fill);
      release_free_heap();
    }
  }
};

Result<RegionTable> RegionTable::build(MpqpMaps maps, int outputs,
                                       std::vector<StoredRegion>& stored) {
  RegionTable t(std::move(maps));
  t.law_ = {t.maps_.num_parameters(), outputs};
  if (outputs < 1 || outputs > t.maps_.mpqp().num_decisions()) {
    return make_error(ErrorCode::kCorrupt, "the answer's size exceeds the problem's variables");
  }
  // The rows and law records are written in place: the arrays never grow
  // once views point into them, and no loading copy doubles the peak.
  RowLayout layout{t.law_.p, std::vector<std::size_t>(stored.size() + 1, 0)};
  for (std::size_t k = 0; k < stored.size(); ++k) {
    // A view's slot counts rows in 16 bits (a region has at most one row a
    // candidate half-space).
    if (stored[k].facets.size() > 0xffff || stored[k].active.size() > 0xffff)
      return make_error(ErrorCode::kCorrupt, "a region with more rows than a store can have");
    layout.first[k + 1] = layout.first[k] + stored[k].facets.size();
  }
  t.rows_.resize(static_cast<std::size_t>(t.law_.p + 1) * layout.first.back());
  t.laws_.resize(stored.size() * static_cast<std::size_t>(t.law_.size()));
  Loader loader{t};
  if (auto s = loader.rebuild(stored, layout); !s) return s.error();
  auto neighbors = find_neighbors(stored, layout, t.rows_.data(), t.maps_.num_constraints());
  if (!neighbors) return neighbors.error();
  release_free_heap();  // the search's tables and the rebuild's workspaces
  loader.make_views(stored, layout.first, neighbors.value());
  return t;
}

template <int P, int K, class V>
int RegionTable::locate_first_hit(const V& x, long long* candidates) const {
  // A region that holds x exactly ends the search; one that holds it only
  // within the boundary tolerance is kept in case an exact one follows (laws
  // can be steep across a facet, so the exact one is the better answer).
  Choice choice;
  for (int id = 0; id < num_regions(); ++id) {
    if (candidates) ++*candidates;
    const double v = view<P, K>(id).violation_upto(x, kBoundaryTolerance);
    if (v <= 0.0) return id;
    choice.offer(id, v);
  }
  return choice.best();
}

template <int P, int K, class V>
int RegionTable::least_violated(const V& x) const {
  int best = -1;
  double best_v = INFINITY;
  for (int id = 0; id < num_regions(); ++id) {
    const double v = view<P, K>(id).violation(x);
    if (v < best_v) {
      best_v = v;
      best = id;
    }
  }
  return best;
}

template double RegionView<kStateDim, kInputDim>::violation_upto<StateVector>(const StateVector&,
                                                                              double) const;
template int RegionTable::locate_first_hit<kStateDim, kInputDim, StateVector>(const StateVector&,
                                                                              long long*) const;
template int RegionTable::least_violated<kStateDim, kInputDim, StateVector>(
    const StateVector&) const;
template int RegionTable::locate_first_hit<Eigen::Dynamic, Eigen::Dynamic, ParamVector>(
    const ParamVector&, long long*) const;
template int RegionTable::least_violated<Eigen::Dynamic, Eigen::Dynamic, ParamVector>(
    const ParamVector&) const;

RegionTable::MemoryParts RegionTable::memory_parts() const {
  return {slots_.size() * sizeof(Slot) + boxes_.size() * sizeof(double),
          rows_.size() * sizeof(double), ints_.size() * sizeof(int), laws_.size() * sizeof(double)};
}

std::size_t RegionTable::memory_bytes() const {
  const MemoryParts p = memory_parts();
  return p.views + p.rows + p.ids + p.laws;
}

}  // namespace flatmpc::index
