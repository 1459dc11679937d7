#include "flatmpc/index/explicit_mpc.hpp"

#include <algorithm>
#include <atomic>
#include <unordered_map>

#include "flatmpc/index/distinct_laws.hpp"
#include "flatmpc/index/parallel.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "nearest_point.hpp"

namespace flatmpc::index {
namespace internal {

// A region while the store loads: owning, filled in parallel, then packed
// into the ExplicitMpc's arrays.
struct RegionData {
  std::vector<int> active, facets, neighbors, facet_neighbor;
  RowMatrix6 H;
  Eigen::VectorXd h;
  Eigen::MatrixXd Fz;
  Eigen::VectorXd fz;
  Eigen::Matrix<double, kStateDim, kStateDim> gamma;
  Eigen::Matrix<double, kStateDim, 1> alpha;
  double beta = 0.0;
  StateVector lower, upper;
};

}  // namespace internal
namespace {

using internal::RegionData;

// Unit half-spaces within this of each other (row and right-hand side) are
// one hyperplane.
constexpr double kSameHyperplane = 1e-7;

bool has_reversed_row(const RegionData& o, const Eigen::Matrix<double, 1, kStateDim>& a, double b) {
  for (Eigen::Index k = 0; k < o.H.rows(); ++k) {
    if ((o.H.row(k) + a).cwiseAbs().maxCoeff() <= kSameHyperplane &&
        std::abs(o.h(k) + b) <= kSameHyperplane)
      return true;
  }
  return false;
}

// One region's half-spaces, law and cost from its active set; an error
// message, or empty. Consumes s's active set and facet ids.
std::string rebuild_region(const MpqpMaps& maps, StoredRegion& s, RegionData* out) {
  const int candidate_rows = maps.num_candidate_rows();
  const auto law = maps.law(s.active);
  if (!law) return "a region's active set is linearly dependent";
  RegionData& r = *out;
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

// Every region rebuilt from its active set (about 30 us each): split over
// the cores, each worker writing its own slots, the first error in region
// order reported.
Result<std::vector<RegionData>> rebuild_regions(const MpqpMaps& maps,
                                                std::vector<StoredRegion>& stored) {
  const int n = static_cast<int>(stored.size());
  std::vector<RegionData> regions(n);
  std::vector<std::string> errors(n);
  std::atomic<int> next{0};
  auto work = [&] {
    for (int id; (id = next.fetch_add(64)) < n;) {
      for (int k = id; k < std::min(n, id + 64); ++k)
        errors[k] = rebuild_region(maps, stored[k], &regions[k]);
    }
  };
  run_on_threads(n < 1024 ? 1 : std::min(8, resolve_threads(0)), [&](bool) { work(); });
  for (const std::string& e : errors) {
    if (!e.empty()) return make_error(ErrorCode::kCorrupt, e);
  }
  return regions;
}

// Neighbours by the builder's rule: across a facet of row j lies the region
// whose active set differs by j (or by j swapped for a dependent row).
Status find_neighbors(std::vector<RegionData>& regions, int m) {
  std::unordered_map<std::vector<int>, int, ActiveSetHash> by_active;
  by_active.reserve(regions.size());
  for (int id = 0; id < static_cast<int>(regions.size()); ++id) {
    if (!by_active.emplace(regions[id].active, id).second) {
      return make_error(ErrorCode::kCorrupt, "two regions share an active set");
    }
  }
  std::vector<int> swapped;
  for (int id = 0; id < static_cast<int>(regions.size()); ++id) {
    RegionData& r = regions[id];
    r.facet_neighbor.assign(r.facets.size(), -1);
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
        r.neighbors.push_back(f->second);
        regions[f->second].neighbors.push_back(id);
        // Of the sets the rule names (a full-rank set swaps the added row
        // for each active one in turn), the region across is the one with
        // this facet's hyperplane reversed among its own.
        if (r.facet_neighbor[fi] < 0 &&
            has_reversed_row(regions[f->second], r.H.row(static_cast<Eigen::Index>(fi)),
                             r.h(static_cast<Eigen::Index>(fi))))
          r.facet_neighbor[fi] = f->second;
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
  for (RegionData& r : regions) {
    std::sort(r.neighbors.begin(), r.neighbors.end());
    r.neighbors.erase(std::unique(r.neighbors.begin(), r.neighbors.end()), r.neighbors.end());
  }
  return Ok{};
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
  auto built = rebuild_regions(mpc.maps_, data.regions);
  if (!built) return built.error();
  std::vector<RegionData>& regions = built.value();
  if (auto s = find_neighbors(regions, mpc.maps_.num_constraints()); !s) return s.error();
  mpc.pack(regions);
  const DistinctLaws laws = distinct_laws(mpc.regions_);
  mpc.distinct_plans_ = laws.plans;
  mpc.distinct_first_moves_ = laws.first_moves;
  return mpc;
}

// control_in's aligned maps rely on laws_ starting 16-byte aligned, as
// operator new gives on this ABI.
static_assert(__STDCPP_DEFAULT_NEW_ALIGNMENT__ >= 16);

void ExplicitMpc::pack(std::vector<RegionData>& regions) {
  // Sizes first: the arrays never grow once views point into them.
  const Eigen::Index nz = regions.empty() ? 0 : regions.front().Fz.rows();
  const LawLayout law(static_cast<int>(nz));
  const std::size_t law_size = law.size;
  std::size_t n_rows = 0, n_ints = 0;
  for (const RegionData& r : regions) {
    n_rows += static_cast<std::size_t>(r.H.rows());
    n_ints += r.active.size() + r.facets.size() + r.facet_neighbor.size() + r.neighbors.size();
  }
  rows_.reserve(n_rows * (kStateDim + 1));
  ints_.reserve(n_ints);
  laws_.reserve(regions.size() * law_size);
  regions_.reserve(regions.size());
  law_size_ = law_size;
  nz_ = static_cast<int>(nz);
  auto ints = [&](const std::vector<int>& v) {
    const std::size_t at = ints_.size();
    ints_.insert(ints_.end(), v.begin(), v.end());
    return std::span<const int>(ints_.data() + at, v.size());
  };
  for (RegionData& d : regions) {
    const Eigen::Index m = d.H.rows();
    const std::size_t at = rows_.size();
    rows_.insert(rows_.end(), d.H.data(), d.H.data() + d.H.size());
    rows_.insert(rows_.end(), d.h.data(), d.h.data() + m);
    // The law record (LawLayout). Every region keeps its own (record id =
    // region id, no lookup table): plans bit for bit equal were looked for
    // and not found (of the paper's 20,125, 19,364 differ by more than
    // 1e-9, and none of the rest is equal).
    const std::size_t law_offset = laws_.size();
    laws_.resize(law_offset + law_size, 0.0);
    double* rec = laws_.data() + law_offset;
    std::copy(d.Fz.data(), d.Fz.data() + d.Fz.size(), rec + law.Fz);
    std::copy(d.gamma.data(), d.gamma.data() + d.gamma.size(), rec + law.gamma);
    std::copy(d.alpha.data(), d.alpha.data() + kStateDim, rec + law.alpha);
    std::copy(d.fz.data(), d.fz.data() + nz, rec + law.fz);
    rec[law.beta] = d.beta;
    // In the order of Region's members; the spans are taken in that order
    // too, so a region's ids lie together.
    const std::span<const int> active = ints(d.active), facets = ints(d.facets);
    const std::span<const int> neighbors = ints(d.neighbors);
    const std::span<const int> facet_neighbor = ints(d.facet_neighbor);
    const Region r{active,
                   facets,
                   Eigen::Map<const RowMatrix6>(rows_.data() + at, m, kStateDim),
                   Eigen::Map<const Eigen::VectorXd>(rows_.data() + at + m * kStateDim, m),
                   Eigen::Map<const Eigen::MatrixXd>(rec + law.Fz, nz, kStateDim),
                   Eigen::Map<const Eigen::VectorXd>(rec + law.fz, nz),
                   Eigen::Map<const Eigen::Matrix<double, kStateDim, kStateDim>>(rec + law.gamma),
                   Eigen::Map<const StateVector>(rec + law.alpha),
                   d.beta,
                   d.lower,
                   d.upper,
                   neighbors,
                   facet_neighbor};
    regions_.push_back(r);
    d = RegionData{};  // the loading copy goes as the packed one grows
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
  // Aligned maps with the plan's six columns fixed: the products load
  // aligned pairs and unroll over the state (a dynamic unaligned plan cost
  // the hinted lookup 16 ns).
  const LawLayout law(nz_);
  const double* rec = laws_.data() + static_cast<std::size_t>(id) * law_size_;
  const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, kStateDim>, Eigen::Aligned16> Fz(
      rec + law.Fz, nz_, kStateDim);
  const Eigen::Map<const Eigen::VectorXd, Eigen::Aligned16> fz(rec + law.fz, nz_);
  const Eigen::Map<const Eigen::Matrix<double, kStateDim, kStateDim>, Eigen::Aligned16> gamma(
      rec + law.gamma);
  const Eigen::Map<const StateVector, Eigen::Aligned16> alpha(rec + law.alpha);
  out->region = id;
  out->sequence = Fz * x + fz;
  out->v = out->sequence.head<kInputDim>();
  out->u = applied_input(out->v, psi, problem_.model);
  out->cost = x.dot(gamma * x) + alpha.dot(x) + rec[law.beta];
  out->fallback = false;
}

ExplicitMpc::MemoryParts ExplicitMpc::memory_parts() const {
  return {regions_.size() * sizeof(Region), rows_.size() * sizeof(double),
          ints_.size() * sizeof(int), laws_.size() * sizeof(double)};
}

std::size_t ExplicitMpc::memory_bytes() const {
  const MemoryParts p = memory_parts();
  return p.views + p.rows + p.ids + p.laws;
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
