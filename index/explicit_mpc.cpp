#include "flatmpc/index/explicit_mpc.hpp"

#include "flatmpc/index/distinct_laws.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "nearest_point.hpp"

namespace flatmpc::index {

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
  auto table = RegionTable::build(std::move(maps).value(), kInputDim, data.regions);
  if (!table) return table.error();
  ExplicitMpc mpc(std::move(data.problem), std::move(table).value());
  mpc.info_ = info;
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

// control_in's aligned map relies on the law records starting 16-byte
// aligned, as operator new gives on this ABI, and on records of an even size.
static_assert(__STDCPP_DEFAULT_NEW_ALIGNMENT__ >= 16 && LawRecord::kSize % 2 == 0 &&
              LawRecord::kF % 2 == 0);

int ExplicitMpc::locate_first_hit(const StateVector& x, long long* candidates) const {
  return table_.locate_first_hit<kStateDim, kInputDim>(x, candidates);
}

void ExplicitMpc::control_in(int id, const StateVector& x, double psi, Control* out) const {
  // An aligned fixed-size map: the product loads aligned pairs and unrolls
  // (a dynamic unaligned plan cost the hinted lookup 16 ns).
  const double* rec = table_.law(id);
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
  const std::optional<ActiveSetLaw> law = maps().plan_law(r.active);
  *plan = law->Fz * x + law->fz;
  plan->head<kInputDim>() = r.first_move(x);
}

int ExplicitMpc::least_violated(const StateVector& x) const {
  return table_.least_violated<kStateDim, kInputDim>(x);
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
  if (mode == LookupMode::kStrict || num_regions() == 0) return EvalStatus::kOutsideFeasibleSet;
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
