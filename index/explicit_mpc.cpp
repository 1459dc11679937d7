#include "flatmpc/index/explicit_mpc.hpp"

#include <algorithm>
#include <atomic>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "active_set_table.hpp"
#include "flatmpc/index/distinct_laws.hpp"
#include "flatmpc/index/move_rule.hpp"
#include "flatmpc/index/parallel.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "nearest_point.hpp"
#include "region_choice.hpp"

namespace flatmpc::index {
namespace {

// Unit half-spaces within this of each other (row and right-hand side) are
// one hyperplane.
constexpr double kSameHyperplane = 1e-7;

// Where the loaded regions' rows lie in rows_: region k's H (row-major) and
// then h start at double (kStateDim + 1) * first[k].
struct RowLayout {
  std::vector<std::size_t> first;  // size regions + 1
  Eigen::Map<const RowMatrix6> H(const double* rows, int k) const {
    return {rows + (kStateDim + 1) * first[k], count(k), kStateDim};
  }
  Eigen::Map<const Eigen::VectorXd> h(const double* rows, int k) const {
    return {rows + (kStateDim + 1) * first[k] + kStateDim * count(k), count(k)};
  }
  Eigen::Index count(int k) const { return static_cast<Eigen::Index>(first[k + 1] - first[k]); }
};

bool has_reversed_row(const Eigen::Map<const RowMatrix6>& H,
                      const Eigen::Map<const Eigen::VectorXd>& h,
                      const Eigen::Matrix<double, 1, kStateDim>& a, double b) {
  for (Eigen::Index k = 0; k < H.rows(); ++k) {
    if ((H.row(k) + a).cwiseAbs().maxCoeff() <= kSameHyperplane &&
        std::abs(h(k) + b) <= kSameHyperplane)
      return true;
  }
  return false;
}

// One region's half-spaces and law record from its active set, written in
// place (rows: its H then h; record: LawRecord); an error message, or empty.
std::string rebuild_region(const MpqpMaps& maps, const StoredRegion& s, double* rows,
                           double* record) {
  const int candidate_rows = maps.num_candidate_rows();
  const auto law = maps.law(s.active, std::span<const int>(s.facets));
  if (!law) return "a region's active set is linearly dependent";
  const auto m = static_cast<Eigen::Index>(s.facets.size());
  Eigen::Map<RowMatrix6> H(rows, m, kStateDim);
  Eigen::Map<Eigen::VectorXd> h(rows + kStateDim * m, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const int id = s.facets[static_cast<std::size_t>(i)];
    if (id >= candidate_rows || law->constant[id]) {
      return "a region refers to a half-space it does not have";
    }
    H.row(i) = law->rows.row(id);
    h(i) = law->rhs(id);
  }
  LawRecord::write(*law, record);
  return {};
}

// Every region rebuilt from its active set (about 8 us each) straight into
// the arrays: split over the cores, each worker writing its own slots, the
// first error in region order reported.
Status rebuild_regions(const MpqpMaps& maps, const std::vector<StoredRegion>& stored,
                       const RowLayout& layout, double* rows, double* laws) {
  std::vector<std::string> errors(stored.size());
  parallel_for(0, stored.size(), 64, [&](std::size_t k) {
    errors[k] = rebuild_region(maps, stored[k], rows + (kStateDim + 1) * layout.first[k],
                               laws + k * LawRecord::kSize);
  });
  for (const std::string& e : errors) {
    if (!e.empty()) return make_error(ErrorCode::kCorrupt, e);
  }
  return Ok{};
}

void release_free_heap() {
#ifdef __GLIBC__
  malloc_trim(0);
#endif
}

using internal::ActiveSetTable;
using internal::LoadedNeighbors;

// Neighbours by the builder's rule: across a facet of row j lies the region
// whose active set differs by j (or by j swapped for a dependent row). Each
// region's search only reads (split over the cores); the lists are then
// made symmetric.
Result<LoadedNeighbors> find_neighbors(const std::vector<StoredRegion>& stored,
                                       const RowLayout& layout, const double* rows, int m) {
  const int n = static_cast<int>(stored.size());
  ActiveSetTable by_active(m, stored.size());
  std::vector<std::uint64_t> keys(stored.size());
  for (int id = 0; id < n; ++id) {
    const std::vector<int>& a = stored[id].active;
    keys[id] = by_active.key(a);
    if (by_active.insert(keys[id], id, [&](int other) { return stored[other].active == a; }) >= 0)
      return make_error(ErrorCode::kCorrupt, "two regions share an active set");
  }
  LoadedNeighbors out;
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

Result<ExplicitMpc> ExplicitMpc::load(const std::string& path) {
  StoreFileInfo info;
  auto data = read_store(path, &info);
  if (!data) return data.error();
  auto out = from_data(std::move(data).value(), info);
  if (!out) return make_error(out.error().code, path + ": " + out.error().message);
  return out;
}

Result<ExplicitMpc> ExplicitMpc::from_data(StoreData data, const StoreFileInfo& info) {
  if (data.kind != ProblemKind::kQuadcopter) {
    return make_error(ErrorCode::kUnsupported,
                      std::string("a store of kind ") + to_string(data.kind) +
                          ", not the quadcopter: this command answers the quadcopter only (for "
                          "other kinds: flatmpc eval --theta, info, verify, SPEC section 13)");
  }
  auto maps = MpqpMaps::create(condense(data.problem));
  if (!maps) return make_error(ErrorCode::kCorrupt, "store problem: " + maps.error().message);
  ExplicitMpc mpc(std::move(data.problem), std::move(maps).value());
  mpc.info_ = info;
  // The rows and law records are written in place: the arrays never grow
  // once views point into them, and no loading copy doubles the peak.
  const std::vector<StoredRegion>& stored = data.regions;
  RowLayout layout;
  layout.first.assign(stored.size() + 1, 0);
  for (std::size_t k = 0; k < stored.size(); ++k) {
    // A view's slot counts rows in 16 bits (a region has at most one row a
    // candidate half-space: 20 Np + 12).
    if (stored[k].facets.size() > 0xffff || stored[k].active.size() > 0xffff)
      return make_error(ErrorCode::kCorrupt, "a region with more rows than a store can have");
    layout.first[k + 1] = layout.first[k] + stored[k].facets.size();
  }
  mpc.rows_.resize((kStateDim + 1) * layout.first.back());
  mpc.laws_.resize(stored.size() * LawRecord::kSize);
  if (auto s = rebuild_regions(mpc.maps_, stored, layout, mpc.rows_.data(), mpc.laws_.data()); !s)
    return s.error();
  auto neighbors = find_neighbors(stored, layout, mpc.rows_.data(), mpc.maps_.num_constraints());
  if (!neighbors) return neighbors.error();
  release_free_heap();  // the search's tables and the rebuild's workspaces
  mpc.make_views(data.regions, layout.first, neighbors.value());
  return mpc;
}

const ExplicitMpc::DistinctCounts& ExplicitMpc::distinct_counts() const {
  std::call_once(distinct_->once, [&] {
    const DistinctLaws laws = distinct_laws(*this);
    distinct_->plans = laws.plans;
    distinct_->first_moves = laws.first_moves;
  });
  return *distinct_;
}

// control_in's aligned map relies on laws_ starting 16-byte aligned, as
// operator new gives on this ABI, and on records of an even size.
static_assert(__STDCPP_DEFAULT_NEW_ALIGNMENT__ >= 16 && LawRecord::kSize % 2 == 0 &&
              LawRecord::kF % 2 == 0);

void ExplicitMpc::make_views(std::vector<StoredRegion>& stored,
                             const std::vector<std::size_t>& row_first,
                             internal::LoadedNeighbors& neighbors) {
  const std::size_t n = stored.size();
  slots_.resize(n);
  std::size_t n_ints = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const StoredRegion& d = stored[k];
    const std::size_t around = neighbors.of_region[k].size();
    slots_[k] = {static_cast<std::uint32_t>(row_first[k]), static_cast<std::uint32_t>(n_ints),
                 static_cast<std::uint16_t>(d.facets.size()),
                 static_cast<std::uint16_t>(d.active.size()), static_cast<std::uint32_t>(around)};
    n_ints += d.active.size() + 2 * d.facets.size() + around;
  }
  ints_.resize(n_ints);
  boxes_.resize(2 * kStateDim * n);
  // Each region's ids in the order region() reads them, so they lie
  // together; the loaded copies go as the arrays fill, in batches after
  // which the heap is trimmed (small blocks freed in the middle of the heap
  // stay resident until glibc is asked: at Np = 5 that had been 140 MB of the
  // peak).
  auto fill = [&](std::size_t k) {
    StoredRegion& d = stored[k];
    std::vector<int>& around = neighbors.of_region[k];
    int* out = ints_.data() + slots_[k].ints;
    out = std::copy(d.active.begin(), d.active.end(), out);
    out = std::copy(d.facets.begin(), d.facets.end(), out);
    out = std::copy(around.begin(), around.end(), out);
    const int* across = neighbors.facet_neighbor.data() + row_first[k];
    std::copy(across, across + d.facets.size(), out);
    double* box = boxes_.data() + 2 * kStateDim * k;
    std::copy(d.lower.data(), d.lower.data() + kStateDim, box);
    std::copy(d.upper.data(), d.upper.data() + kStateDim, box + kStateDim);
    d = StoredRegion{};
    around = std::vector<int>{};
  };
  constexpr std::size_t kBatch = 65536;
  for (std::size_t first = 0; first < n; first += kBatch) {
    parallel_for(first, std::min(n, first + kBatch), 64, fill);
    release_free_heap();
  }
}

double Region::violation_upto(const StateVector& x, double tol) const {
  double worst = -INFINITY;
  for (Eigen::Index i = 0; i < H.rows(); ++i) {
    worst = std::max(worst, H.row(i).dot(x) - h(i));
    if (worst > tol) return worst;
  }
  return worst;
}

int ExplicitMpc::locate_first_hit(const StateVector& x, long long* candidates) const {
  // A region that holds x exactly ends the search; one that holds it only
  // within the boundary tolerance is kept in case an exact one follows (laws
  // can be steep across a facet, so the exact one is the better answer).
  Choice choice;
  for (int id = 0; id < num_regions(); ++id) {
    if (candidates) ++*candidates;
    const double v = region(id).violation_upto(x, kBoundaryTolerance);
    if (v <= 0.0) return id;
    choice.offer(id, v);
  }
  return choice.best();
}

void ExplicitMpc::control_in(int id, const StateVector& x, double psi, Control* out) const {
  // An aligned fixed-size map: the product loads aligned pairs and unrolls
  // (a dynamic unaligned plan cost the hinted lookup 16 ns).
  const double* rec = laws_.data() + static_cast<std::size_t>(id) * LawRecord::kSize;
  const Eigen::Map<const Eigen::Matrix<double, kInputDim, kStateDim>, Eigen::Aligned16> F(
      rec + LawRecord::kF);
  out->region = id;
  out->v = F * x + Eigen::Map<const InputVector>(rec + LawRecord::kMu);
  out->u = applied_input(out->v, psi, problem_.model);
  out->cost = LawRecord::cost(rec, x);
  out->sequence.resize(0);
  out->fallback = false;
}

void ExplicitMpc::plan_in(int id, const StateVector& x, Eigen::VectorXd* plan) const {
  const Region r = region(id);
  // The active set was solved at load, so its plan law exists.
  const std::optional<ActiveSetLaw> law = maps_.plan_law(r.active);
  *plan = law->Fz * x + law->fz;
  plan->head<kInputDim>() = r.first_move(x);
}

ExplicitMpc::MemoryParts ExplicitMpc::memory_parts() const {
  return {slots_.size() * sizeof(Slot) + boxes_.size() * sizeof(double),
          rows_.size() * sizeof(double), ints_.size() * sizeof(int), laws_.size() * sizeof(double)};
}

std::size_t ExplicitMpc::memory_bytes() const {
  const MemoryParts p = memory_parts();
  return p.views + p.rows + p.ids + p.laws;
}

int ExplicitMpc::least_violated(const StateVector& x) const {
  int best = -1;
  double best_v = INFINITY;
  for (int id = 0; id < num_regions(); ++id) {
    const double v = region(id).violation(x);
    if (v < best_v) {
      best_v = v;
      best = id;
    }
  }
  return best;
}

bool ExplicitMpc::clip_plan_into_sv(Eigen::VectorXd* plan) const {
  const Polytope& S = problem_.sv.facets;
  auto solver = DenseQpSolver::create(Eigen::MatrixXd::Identity(kInputDim, kInputDim), S.H);
  if (!solver) return false;
  for (Eigen::Index k = 0; k + kInputDim <= plan->size(); k += kInputDim) {
    const Eigen::VectorXd v = plan->segment(k, kInputDim);
    if (S.max_violation(v) <= 0) continue;
    if (solver.value().solve(-v, S.h) != QpOutcome::kOptimal) return false;
    plan->segment(k, kInputDim) = solver.value().z();
  }
  return true;
}

StateVector ExplicitMpc::clip_into_domain(const StateVector& x) const {
  Eigen::VectorXd lo, hi;
  problem_.mpc.X.axis_bounds(&lo, &hi);
  return x.cwiseMax(lo).cwiseMin(hi);
}

EvalStatus ExplicitMpc::evaluate_outside(const StateVector& x, double psi, LookupMode mode,
                                         Control* out, int clipped_region, Detail detail) const {
  if (mode == LookupMode::kStrict || slots_.empty()) return EvalStatus::kOutsideFeasibleSet;
  const StateVector xc = clip_into_domain(x);
  int id = clipped_region;
  StateVector at = xc;
  if (id < 0 || id >= num_regions()) {
    id = least_violated(xc);
    const Region r = region(id);
    const NearestPoint p = nearest_point(r.H, r.h, xc);
    // Unsure where the region is: its law is not evaluated elsewhere.
    if (p.outcome != QpOutcome::kOptimal) return EvalStatus::kFailed;
    at = p.point;
  }
  control_in(id, at, psi, out);
  if (detail == Detail::kPlan) {
    plan_in(id, at, &out->sequence);
  } else {
    out->sequence = out->v;
  }
  if (!clip_plan_into_sv(&out->sequence)) return EvalStatus::kFailed;
  out->v = out->sequence.head<kInputDim>();
  if (detail == Detail::kFirstMove) out->sequence.resize(0);
  out->u = applied_input(out->v, psi, problem_.model);
  out->fallback = true;
  return EvalStatus::kOk;
}

}  // namespace flatmpc::index
