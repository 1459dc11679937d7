#include "flatmpc/partition/feasible_set.hpp"

#include <cmath>

namespace flatmpc::partition {

index::Result<FeasibleSetOracle> FeasibleSetOracle::create(const index::CondensedMpqp& mpqp,
                                                           const FeasibilityOptions& options) {
  if (!(options.margin >= 0))
    return index::make_error(index::ErrorCode::kInvalidArgument, "margin must be >= 0");
  auto qp = index::DenseQpSolver::create(mpqp.H, mpqp.G, options.qp);
  if (!qp) return qp.error();
  return FeasibleSetOracle(mpqp, options, std::move(qp).value());
}

FeasibleSetOracle::FeasibleSetOracle(const index::CondensedMpqp& mpqp,
                                     const FeasibilityOptions& options, index::DenseQpSolver qp)
    : mpqp_(&mpqp), options_(options), qp_(std::move(qp)) {
  shrink_.resize(mpqp.num_constraints());
  for (int i = 0; i < mpqp.num_constraints(); ++i) {
    shrink_(i) =
        options.margin * std::sqrt(mpqp.G.row(i).squaredNorm() + mpqp.S.row(i).squaredNorm());
  }
}

index::QpOutcome FeasibleSetOracle::decide(const Eigen::VectorXd& x) {
  by_simplex_ = false;
  const Eigen::VectorXd f = mpqp_->linear_term(x), b = mpqp_->w + mpqp_->S * x - shrink_;
  index::QpOutcome outcome = qp_.solve(f, b);
  // The QP's tolerances are distances in its least-distance space, where a
  // row of G R^-1 can be 1e4 times longer than G's: an "optimal" plan 3.5e-5
  // outside a row once passed for a feasible state where no plan exists
  // (806 of the sv_5_3 store's 817 holes, issue 27). A plan proves
  // feasibility only when it holds every row within half the margin.
  if (outcome == index::QpOutcome::kOptimal && !holds_rows(b, qp_.z())) {
    outcome = index::QpOutcome::kIterationLimit;
  }
  if (outcome != index::QpOutcome::kIterationLimit || !options_.simplex_fallback) return outcome;
  outcome = decide_by_simplex(b);
  by_simplex_ = outcome != index::QpOutcome::kIterationLimit;
  return outcome;
}

bool FeasibleSetOracle::holds_rows(const Eigen::VectorXd& b, const Eigen::VectorXd& z) const {
  return ((b + 0.5 * shrink_ - mpqp_->G * z).array() >= 0.0).all();
}

// Whether {z : G z <= b} is empty, by GLPK's simplex: a point found is
// checked as the QP's is (GLPK's own tolerance, 1e-10, is looser than the
// margin); kIterationLimit when neither is shown.
index::QpOutcome FeasibleSetOracle::decide_by_simplex(const Eigen::VectorXd& b) {
  if (!simplex_) {
    auto lp = LpSolver::create(mpqp_->G);
    if (!lp) return index::QpOutcome::kIterationLimit;
    simplex_.emplace(std::move(lp).value());
  }
  const Eigen::VectorXd none = Eigen::VectorXd::Zero(mpqp_->num_decisions());
  switch (simplex_->minimize_by_simplex(none, b)) {
    case LpOutcome::kInfeasible:
      return index::QpOutcome::kInfeasible;
    case LpOutcome::kOptimal:
      return holds_rows(b, simplex_->y()) ? index::QpOutcome::kOptimal
                                          : index::QpOutcome::kIterationLimit;
    default:
      return index::QpOutcome::kIterationLimit;
  }
}

}  // namespace flatmpc::partition
