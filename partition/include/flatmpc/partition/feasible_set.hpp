// Whether a state lies in the mpQP's feasible set {x : some z has
// G z <= w + S x}, with every row tightened by a margin (relative to the
// row's norm over (z, x)): the coverage certificate's test of where the
// feasible set ends. A state is feasible only when a plan that holds every
// tightened row is found and checked, infeasible only when the QP or GLPK's
// simplex proves it, and unknown (kIterationLimit) otherwise: unknown is
// never taken as either.
//
// Not thread-safe: one per thread.
#pragma once

#include <Eigen/Core>
#include <optional>

#include "flatmpc/index/mpqp.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/status.hpp"
#include "flatmpc/partition/lp.hpp"

namespace flatmpc::partition {

struct FeasibilityOptions {
  double margin = 1e-9;          // the rows' tightening, relative to |(G_i, S_i)|
  index::QpOptions qp;           // the QP that decides first
  bool simplex_fallback = true;  // GLPK decides what the QP leaves undecided
};

class FeasibleSetOracle {
 public:
  static index::Result<FeasibleSetOracle> create(const index::CondensedMpqp& mpqp,
                                                 const FeasibilityOptions& options);

  // kOptimal (feasible with the margin), kInfeasible, or kIterationLimit
  // (undecided). Precondition: x finite, of the mpQP's parameter size.
  index::QpOutcome decide(const Eigen::VectorXd& x);
  // Whether the last decide() needed GLPK's simplex (and it decided).
  bool decided_by_simplex() const { return by_simplex_; }

 private:
  FeasibleSetOracle(const index::CondensedMpqp& mpqp, const FeasibilityOptions& options,
                    index::DenseQpSolver qp);
  index::QpOutcome decide_by_simplex(const Eigen::VectorXd& b);
  // Whether plan z holds G z <= b (the tightened rows) within half the
  // margin: then it holds the rows themselves with half the margin to spare.
  bool holds_rows(const Eigen::VectorXd& b, const Eigen::VectorXd& z) const;

  const index::CondensedMpqp* mpqp_;
  FeasibilityOptions options_;
  index::DenseQpSolver qp_;
  std::optional<LpSolver> simplex_;  // made on first need
  Eigen::VectorXd shrink_;
  bool by_simplex_ = false;
};

}  // namespace flatmpc::partition
