// Small dense linear programs for the builder, solved by the proximal-point
// method on the project's dual active-set QP solver:
//   y+ = argmin c'y + rho/2 |y - y_k|^2  s.t.  A y <= b,
// which is finite for LPs: it stops when a step no longer moves. One LpSolver
// keeps its matrix A and solves for many (c, b), warm-starting each QP.
//
// Preconditions: the feasible set is bounded (the builder always includes the
// parameter box).
//
// Certified answers: given a box known to hold an optimum (set_enclosure),
// every answer comes with a lower bound on the optimum from weak duality,
//   c'y* = -lambda'A y* + r'y* >= -lambda'b + min over the box of r'y,
// with lambda >= 0 the last step's multipliers and r = c + A'lambda. The
// bound holds whatever the QP's round-off, so a step that stalled on a wrong
// face (seen on nearly parallel rows, off by 0.4) cannot pass for optimal.
// Without an enclosure the bound is an estimate from |y|. A solve the proximal method cannot finish
// (degenerate vertices) is retried with tie-breaking relaxations, then handed to GLPK. Not
// thread-safe; one per thread.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "flatmpc/index/qp_solver.hpp"

namespace flatmpc::partition {

struct LpOptions {
  double rho = 1e-4;            // proximal weight (relative to |c| = 1)
  int max_outer = 60;           // proximal steps
  double singular_tol = 1e-11;  // the QP solver's dependency test (see QpOptions)
  // When the active-set method fails on a degenerate vertex, the solve is
  // retried with every right-hand side relaxed by a distinct amount of at
  // most this (absolute), which breaks the ties; answers move by as much.
  double tie_break = 2e-9;
  // Bound on the objective's gap (|c| = 1) that ends a solve on a fixed face
  // (see LpSolver::proximal); well below the builder's redundancy_tol.
  double gap_tol = 5e-11;
  // A solve that runs out of steps on one face with a gap bound below this is
  // still answered (with the bound in gap()); above it, it fails.
  double loose_gap_tol = 1e-8;
  // With an enclosure (proven bounds), a solve that stalls on one face is
  // answered when its proven gap is below this, else it fails at once. The
  // builder's decisions add the gap (boxes wider, rows kept), so a larger
  // gap costs a little tightness, never correctness.
  double certified_gap_tol = 1e-6;
};

enum class LpOutcome { kOptimal, kInfeasible, kFailed };

class LpSolver {
 public:
  // Fails when A has non-finite entries.
  static index::Result<LpSolver> create(const Eigen::MatrixXd& A, const LpOptions& options = {});

  // A box that holds an optimum of every LP solved next (for the builder's
  // LPs: the parameter box, which holds their feasible sets).
  void set_enclosure(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi);

  // min c'y s.t. A y <= b, starting from y0 (any point; the solve moves from it).
  LpOutcome minimize(const Eigen::VectorXd& c, const Eigen::VectorXd& b, const Eigen::VectorXd& y0);

  // The same LP by GLPK's simplex alone (about 0.1 ms; one at a time).
  LpOutcome minimize_by_simplex(const Eigen::VectorXd& c, const Eigen::VectorXd& b);

  const Eigen::VectorXd& y() const { return y_; }
  double value() const { return value_; }
  // After kOptimal: value() exceeds the LP's optimum by at most gap() (GLPK's
  // answers too: proven from its multipliers with an enclosure, 0 without),
  // so value() - gap() is a lower bound on the optimum (a proven one with an
  // enclosure). Decisions made on value() must allow for it.
  double gap() const { return gap_; }
  int qp_solves() const { return qp_solves_; }
  // Solves handed to GLPK after the proximal method failed twice.
  int fallbacks() const { return fallbacks_; }

 private:
  LpSolver(index::DenseQpSolver s, LpOptions o) : qp_(std::move(s)), options_(o) {}
  LpOutcome proximal(const Eigen::VectorXd& c, const Eigen::VectorXd& b, const Eigen::VectorXd& y0);
  // The largest t >= 0 with A (y + t dir) <= b on the rows dir moves towards
  // (0 when none bounds it).
  double ray_to_boundary(const Eigen::VectorXd& b, const Eigen::VectorXd& y,
                         const Eigen::VectorXd& dir) const;
  // The weak-duality lower bound on the optimum from multipliers lambda >= 0
  // of A y <= b (-inf without an enclosure).
  double dual_bound(const Eigen::VectorXd& c, const Eigen::VectorXd& b,
                    const Eigen::VectorXd& lambda) const;
  index::DenseQpSolver qp_;
  LpOptions options_;
  Eigen::MatrixXd A_;
  Eigen::VectorXd lo_, hi_;  // the enclosure; empty when none was given
  int fallbacks_ = 0;
  Eigen::VectorXd y_, f_;
  std::vector<int> warm_;
  double value_ = 0.0;
  double gap_ = 0.0;
  int qp_solves_ = 0;
};

// The largest ball {|y - center| <= radius} inside {A y <= b} (rows of A unit
// norm). radius < 0 means the set is empty; a tiny radius means it is thin.
struct ChebyshevBall {
  Eigen::VectorXd center;
  double radius = -1.0;
  bool ok = false;  // false when the LP failed
};
// With lo/hi (a box holding the set, when it is not empty) the LP's answer is
// certified (see set_enclosure); without, its gap is estimated.
ChebyshevBall chebyshev_ball(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                             const Eigen::VectorXd& hint, double radius_cap,
                             const Eigen::VectorXd* lo = nullptr,
                             const Eigen::VectorXd* hi = nullptr);

}  // namespace flatmpc::partition
