#include "flatmpc/index/online_mpc.hpp"

#include <algorithm>
#include <utility>

namespace flatmpc::index {

Result<OnlineMpc::Stage> OnlineMpc::make_stage(CondensedMpqp q, const QpOptions& options) {
  auto s = DenseQpSolver::create(q.H, q.G, options);
  if (!s) return s.error();
  Stage st{std::move(q), std::move(s).value(), {}, {}};
  const Eigen::MatrixXd& Ri = st.solver.r_inverse();
  st.D = st.mpqp.S + st.solver.m_matrix() * Ri.transpose() * st.mpqp.F;
  st.K = Ri * Ri.transpose() * st.mpqp.F;
  return st;
}

OnlineMpc::OnlineMpc(Problem p, Stage strict, Stage relaxed)
    : problem_(std::move(p)), strict_(std::move(strict)), relaxed_(std::move(relaxed)) {
  d_.resize(strict_.mpqp.num_constraints());
  z_.resize(strict_.mpqp.num_decisions());
}

Result<OnlineMpc> OnlineMpc::create(const Problem& problem, const QpOptions& options) {
  CondensedMpqp q = condense(problem);
  CondensedMpqp rq = input_rows_only(q);
  auto strict = make_stage(std::move(q), options);
  if (!strict) return strict.error();
  auto relaxed = make_stage(std::move(rq), options);
  if (!relaxed) return relaxed.error();
  return OnlineMpc(problem, std::move(strict).value(), std::move(relaxed).value());
}

EvalStatus OnlineMpc::solve(Stage& stage, const StateVector& x, std::span<const int> warm_start) {
  d_.resize(stage.mpqp.num_constraints());
  d_ = stage.mpqp.w;
  d_.noalias() += stage.D * x;
  const QpOutcome outcome = stage.solver.solve_least_distance(d_, warm_start);
  if (outcome == QpOutcome::kInfeasible) return EvalStatus::kOutsideFeasibleSet;
  if (outcome != QpOutcome::kOptimal) return EvalStatus::kFailed;
  z_.noalias() = stage.solver.r_inverse() * stage.solver.u();
  z_.noalias() -= stage.K * x;
  return EvalStatus::kOk;
}

void OnlineMpc::fill(const Stage& stage, const StateVector& x, double psi, Control* out) const {
  out->region = -1;
  out->sequence = z_;
  out->v = z_.head<kInputDim>();
  out->u = applied_input(out->v, psi, problem_.model);
  out->cost = stage.mpqp.cost(x, z_);
}

EvalStatus OnlineMpc::evaluate(const StateVector& x, double psi, LookupMode mode, Control* out,
                               std::span<const int> warm_start) {
  const Polytope& X = strict_.mpqp.domain;
  if (X.max_violation(x) <= kBoundaryTolerance) {
    const EvalStatus st = solve(strict_, x, warm_start);
    if (st == EvalStatus::kOk) {
      fill(strict_, x, psi, out);
      out->fallback = false;
      return st;
    }
    if (st == EvalStatus::kFailed || mode == LookupMode::kStrict) return st;
  } else if (mode == LookupMode::kStrict) {
    return EvalStatus::kOutsideFeasibleSet;
  }
  // Nearest: clip into the parameter box (X is a box, see partition/config)
  // and drop the state constraints, which keeps the inputs in S_v.
  Eigen::VectorXd lo, hi;
  X.axis_bounds(&lo, &hi);
  const StateVector xc = x.cwiseMax(lo).cwiseMin(hi);
  if (solve(relaxed_, xc, {}) != EvalStatus::kOk) return EvalStatus::kFailed;
  fill(relaxed_, xc, psi, out);
  out->fallback = true;
  return EvalStatus::kOk;
}

}  // namespace flatmpc::index
