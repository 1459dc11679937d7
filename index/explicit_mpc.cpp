#include "flatmpc/index/explicit_mpc.hpp"

#include <algorithm>
#include <atomic>
#include <unordered_map>

#include "flatmpc/index/distinct_laws.hpp"
#include "flatmpc/index/parallel.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "nearest_point.hpp"

namespace flatmpc::index {
namespace {

// Unit half-spaces within this of each other (row and right-hand side) are
// one hyperplane.
constexpr double kSameHyperplane = 1e-7;

bool has_reversed_row(const Region& o, const Eigen::Matrix<double, 1, kStateDim>& a, double b) {
  for (Eigen::Index k = 0; k < o.H.rows(); ++k) {
    if ((o.H.row(k) + a).cwiseAbs().maxCoeff() <= kSameHyperplane &&
        std::abs(o.h(k) + b) <= kSameHyperplane)
      return true;
  }
  return false;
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
  auto maps = MpqpMaps::create(condense(data.problem));
  if (!maps) return make_error(ErrorCode::kCorrupt, "store problem: " + maps.error().message);
  ExplicitMpc mpc(std::move(data.problem), std::move(maps).value());
  mpc.info_ = info;
  if (auto s = mpc.rebuild_regions(data.regions); !s) return s.error();
  std::unordered_map<std::vector<int>, int, ActiveSetHash> by_active;
  by_active.reserve(mpc.regions_.size());
  for (int id = 0; id < static_cast<int>(mpc.regions_.size()); ++id) {
    if (!by_active.emplace(mpc.regions_[id].active, id).second) {
      return make_error(ErrorCode::kCorrupt, "two regions share an active set");
    }
  }
  // Neighbours by the builder's rule: across a facet of row j lies the region
  // whose active set differs by j (or by j swapped for a dependent row).
  const int m = mpc.maps_.num_constraints();
  std::vector<int> swapped;
  for (int id = 0; id < static_cast<int>(mpc.regions_.size()); ++id) {
    const Region& r = mpc.regions_[id];
    mpc.regions_[id].facet_neighbor.assign(r.facets.size(), -1);
    for (size_t fi = 0; fi < r.facets.size(); ++fi) {
      const int j = r.facets[fi];
      if (j >= m) continue;
      std::vector<int> other = r.active;
      const auto it = std::lower_bound(other.begin(), other.end(), j);
      if (it != other.end() && *it == j) {
        other.erase(it);
      } else {
        other.insert(it, j);
      }
      auto add = [&](const std::vector<int>& key) {
        const auto f = by_active.find(key);
        if (f == by_active.end()) return;
        mpc.regions_[id].neighbors.push_back(f->second);
        mpc.regions_[f->second].neighbors.push_back(id);
        // Of the sets the rule names (a full-rank set swaps the added row
        // for each active one in turn), the region across is the one with
        // this facet's hyperplane reversed among its own.
        if (mpc.regions_[id].facet_neighbor[fi] < 0 &&
            has_reversed_row(mpc.regions_[f->second], r.H.row(static_cast<Eigen::Index>(fi)),
                             r.h(static_cast<Eigen::Index>(fi))))
          mpc.regions_[id].facet_neighbor[fi] = f->second;
      };
      add(other);
      if (other.size() > r.active.size()) {  // swaps, for dependent rows
        for (int drop : r.active) {
          swapped.clear();
          for (int v : other) {
            if (v != drop) swapped.push_back(v);
          }
          add(swapped);
        }
      }
    }
  }
  for (Region& r : mpc.regions_) {
    std::sort(r.neighbors.begin(), r.neighbors.end());
    r.neighbors.erase(std::unique(r.neighbors.begin(), r.neighbors.end()), r.neighbors.end());
  }
  const DistinctLaws laws = distinct_laws(mpc.regions_);
  mpc.distinct_plans_ = laws.plans;
  mpc.distinct_first_moves_ = laws.first_moves;
  return mpc;
}

Status ExplicitMpc::rebuild_regions(std::vector<StoredRegion>& stored) {
  const int candidate_rows = maps_.num_candidate_rows();
  const int n = static_cast<int>(stored.size());
  regions_.assign(n, Region{});
  // Each region's law is rebuilt independently (about 30 us each): split
  // over the cores, each worker writing its own slots, the first error in
  // region order reported.
  std::vector<std::string> errors(n);
  std::atomic<int> next{0};
  auto work = [&] {
    for (int id; (id = next.fetch_add(64)) < n;) {
      for (int k = id; k < std::min(n, id + 64); ++k)
        errors[k] = rebuild_region(stored[k], candidate_rows, &regions_[k]);
    }
  };
  run_on_threads(n < 1024 ? 1 : std::min(8, resolve_threads(0)), [&](bool) { work(); });
  for (const std::string& e : errors) {
    if (!e.empty()) return make_error(ErrorCode::kCorrupt, e);
  }
  return Ok{};
}

std::string ExplicitMpc::rebuild_region(StoredRegion& s, int candidate_rows, Region* out) const {
  const auto law = maps_.law(s.active);
  if (!law) return "a region's active set is linearly dependent";
  Region& r = *out;
  r.H.resize(static_cast<Eigen::Index>(s.facets.size()), kStateDim);
  r.h.resize(static_cast<Eigen::Index>(s.facets.size()));
  for (size_t i = 0; i < s.facets.size(); ++i) {
    if (s.facets[i] >= candidate_rows || law->constant[s.facets[i]]) {
      return "a region refers to a half-space it does not have";
    }
    r.H.row(static_cast<Eigen::Index>(i)) = law->rows.row(s.facets[i]);
    r.h(static_cast<Eigen::Index>(i)) = law->rhs(s.facets[i]);
  }
  r.Fz = law->Fz;
  r.fz = law->fz;
  r.gamma = law->gamma;
  r.alpha = law->alpha;
  r.beta = law->beta;
  r.lower = s.lower;
  r.upper = s.upper;
  r.active = std::move(s.active);
  r.facets = std::move(s.facets);
  return {};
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
  int best = -1;
  double best_violation = INFINITY;
  for (int id = 0; id < static_cast<int>(regions_.size()); ++id) {
    if (candidates) ++*candidates;
    const double v = regions_[id].violation_upto(x, kBoundaryTolerance);
    if (v <= 0.0) return id;
    if (v <= kBoundaryTolerance && v < best_violation) {
      best_violation = v;
      best = id;
    }
  }
  return best;
}

void ExplicitMpc::control_in(int id, const StateVector& x, double psi, Control* out) const {
  const Region& r = regions_[id];
  out->region = id;
  out->sequence = r.Fz * x + r.fz;
  out->v = out->sequence.head<kInputDim>();
  out->u = applied_input(out->v, psi, problem_.model);
  out->cost = r.cost(x);
  out->fallback = false;
}

std::size_t Region::memory_bytes() const {
  return sizeof(Region) +
         sizeof(double) * static_cast<std::size_t>(H.size() + h.size() + Fz.size() + fz.size()) +
         sizeof(int) * (active.capacity() + facets.capacity() + neighbors.capacity() +
                        facet_neighbor.capacity());
}

std::size_t ExplicitMpc::memory_bytes() const {
  std::size_t n = regions_.capacity() * sizeof(Region);
  for (const Region& r : regions_) n += r.memory_bytes() - sizeof(Region);
  return n;
}

int ExplicitMpc::least_violated(const StateVector& x) const {
  int best = -1;
  double best_v = INFINITY;
  for (int id = 0; id < static_cast<int>(regions_.size()); ++id) {
    const double v = regions_[id].violation(x);
    if (v < best_v) {
      best_v = v;
      best = id;
    }
  }
  return best;
}

void ExplicitMpc::clip_plan_into_sv(Eigen::VectorXd* plan) const {
  const Polytope& S = problem_.sv.facets;
  auto solver = DenseQpSolver::create(Eigen::MatrixXd::Identity(kInputDim, kInputDim), S.H);
  if (!solver) return;
  for (Eigen::Index k = 0; k + kInputDim <= plan->size(); k += kInputDim) {
    const Eigen::VectorXd v = plan->segment(k, kInputDim);
    if (S.max_violation(v) <= 0) continue;
    if (solver.value().solve(-v, S.h) == QpOutcome::kOptimal) {
      plan->segment(k, kInputDim) = solver.value().z();
    }
  }
}

StateVector ExplicitMpc::clip_into_domain(const StateVector& x) const {
  Eigen::VectorXd lo, hi;
  problem_.mpc.X.axis_bounds(&lo, &hi);
  return x.cwiseMax(lo).cwiseMin(hi);
}

EvalStatus ExplicitMpc::evaluate_outside(const StateVector& x, double psi, LookupMode mode,
                                         Control* out, int clipped_region) const {
  if (mode == LookupMode::kStrict || regions_.empty()) return EvalStatus::kOutsideFeasibleSet;
  const StateVector xc = clip_into_domain(x);
  if (clipped_region >= 0 && clipped_region < static_cast<int>(regions_.size())) {
    control_in(clipped_region, xc, psi, out);
  } else {
    const int near = least_violated(xc);
    const Region& r = regions_[near];
    const NearestPoint p = nearest_point(r.H, r.h, xc);
    control_in(near, p.outcome == QpOutcome::kOptimal ? p.point : xc, psi, out);
  }
  clip_plan_into_sv(&out->sequence);
  out->v = out->sequence.head<kInputDim>();
  out->u = applied_input(out->v, psi, problem_.model);
  out->fallback = true;
  return EvalStatus::kOk;
}

}  // namespace flatmpc::index
