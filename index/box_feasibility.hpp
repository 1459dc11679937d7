// Internal to the index library: whether a polytope {x : A x <= c} meets a
// box [lo, hi], decided by the LP  min t  s.t.  A x - t <= c,  lo <= x <= hi
// (its optimum t* is the least worst violation over the box), solved by a
// primal active-set method with Bland's rule. The answer is a proof either
// way or unknown:
//  - kOptimal (meets): a point of the box whose worst violation is t* <= 0;
//  - kInfeasible (misses): the optimum's multipliers y >= 0 on the rows of A,
//    checked afterwards by weak duality, whatever the method's round-off:
//    min over the box of y'A x exceeds y'c, so no point of the box satisfies
//    the sum of the rows y weighs, let alone every row;
//  - kIterationLimit (unknown): neither was shown (the caller decides which
//    way is safe).
// Written for the cut tree's cells: rows of 6 unknowns, many of them nearly
// parallel (a cut is a rounded facet), where the least-distance QP's dual
// ray fails on the ill-conditioned working sets it builds.
#pragma once

#include <Eigen/Core>

#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/qp_solver.hpp"

namespace flatmpc::index::internal {

struct BoxFeasibility {
  QpOutcome outcome = QpOutcome::kIterationLimit;
  StateVector point = StateVector::Zero();  // kOptimal: a point in both
  double worst = 0.0;                       // t*, the least worst violation (when solved)
};

// start: where the search begins (clipped into the box). Rows of A need not
// be normalised; margin is what t* must exceed for kInfeasible (proofs are
// checked against it too).
BoxFeasibility box_feasibility(const Eigen::MatrixXd& A, const Eigen::VectorXd& c,
                               const StateVector& lo, const StateVector& hi,
                               const StateVector& start, double margin = 1e-12);

}  // namespace flatmpc::index::internal
