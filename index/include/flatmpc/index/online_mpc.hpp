// The MPC solved online at each state with the dense QP solver: the
// `online_qp` baseline, and the reference the explicit solution is held to.
//
// Thread-safety: evaluate() uses the object's solver workspace, so an
// OnlineMpc serves one thread at a time; copy it for each thread.
#pragma once

#include <span>

#include "flatmpc/index/control.hpp"
#include "flatmpc/index/mpqp.hpp"
#include "flatmpc/index/qp_solver.hpp"

namespace flatmpc::index {

class OnlineMpc {
 public:
  static Result<OnlineMpc> create(const Problem& problem, const QpOptions& options = {});

  // Solves the MPC at x (m, m/s). A state outside the parameter domain X (by
  // more than kBoundaryTolerance) or with an infeasible QP is outside the
  // feasible set; in nearest mode it is answered instead by the problem with
  // the state constraints dropped (inputs still in S_v, x clipped into X) and
  // fallback = true. warm_start lists constraint rows to start from.
  EvalStatus evaluate(const StateVector& x, double psi, LookupMode mode, Control* out,
                      std::span<const int> warm_start = {});

  const Problem& problem() const { return problem_; }
  const CondensedMpqp& mpqp() const { return strict_.mpqp; }
  // The solver of the last strict solve (active set, multipliers).
  const DenseQpSolver& solver() const { return strict_.solver; }

 private:
  // One QP with its parametric maps d(x) = w + D x and z = R^{-1} u - K x,
  // D = S + M R^{-T} F, K = H^{-1} F.
  struct Stage {
    CondensedMpqp mpqp;
    DenseQpSolver solver;
    Eigen::MatrixXd D, K;
  };
  static Result<Stage> make_stage(CondensedMpqp q, const QpOptions& options);
  OnlineMpc(Problem p, Stage strict, Stage relaxed);
  EvalStatus solve(Stage& stage, const StateVector& x, std::span<const int> warm_start);
  void fill(const Stage& stage, const StateVector& x, double psi, Control* out) const;

  Problem problem_;
  Stage strict_;
  Stage relaxed_;  // input rows only
  Eigen::VectorXd d_, z_;
};

}  // namespace flatmpc::index
