// Dense, strictly convex QP solver: a dual active-set method on the
// least-distance form of the problem (in the spirit of DAQP, Arnstrom,
// Bemporad and Axehill 2022).
//
//   min 1/2 z'Hz + f'z   s.t.   G z <= b          (H symmetric positive definite)
//
// With H = R'R and u = R z + R^{-T} f the problem becomes the least-distance
// problem  min 1/2 |u|^2  s.t.  M u <= d,  M = G R^{-1},  d = b + M R^{-T} f,
// whose dual  min 1/2 l'MM'l + d'l, l >= 0  is solved by a primal active-set
// method: the working set holds linearly independent rows of M, kept in an
// incrementally updated Cholesky factor of M_A M_A'. Linear dependence (LICQ
// failure, more active rows than variables) is resolved by a step in the
// null space; an unbounded dual ray proves the QP infeasible.
//
// Thread-safety: a solver owns its workspace, so solve() mutates it. Use one
// solver per thread; copies are independent.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "flatmpc/index/status.hpp"

namespace flatmpc::index {

struct QpOptions {
  // Largest number of working-set changes before giving up.
  int max_iterations = 500;
  // After this many working-set changes the entering and leaving rows are
  // chosen by lowest index (Bland's rule), which ends cycling on degenerate
  // vertices at the price of slower progress.
  int bland_after = 60;
  // A constraint counts as violated when its slack, scaled to unit row norm in
  // the least-distance space, is below -primal_tol.
  double primal_tol = 1e-10;
  // A proof of infeasibility (a dual ray) is accepted only when the violated
  // row misses by more than this (same scaling); below it, the violation is
  // round-off at an over-determined vertex and the point is returned optimal.
  double infeasibility_tol = 1e-8;
  // A multiplier counts as negative when below -dual_tol (scaled by its row
  // norm).
  double dual_tol = 1e-12;
  // A new row is linearly dependent on the working set when the Cholesky pivot
  // falls below singular_tol times its squared norm.
  double singular_tol = 1e-11;
  // Precompute MM' (m x m) at create(): the fastest choice for a solver that
  // is reused; one-shot solvers (the builder's LPs) skip it.
  bool precompute_gram = true;

  Status is_valid() const;
};

// What a solve that ran found; separate from call errors (Result/Error).
// kIterationLimit is "no answer": the iteration limit, or a working set too
// ill-conditioned to hold its own rows (never kOptimal for a point that
// misses a row by more than infeasibility_tol).
enum class QpOutcome { kOptimal, kInfeasible, kIterationLimit };
const char* to_string(QpOutcome outcome);

class DenseQpSolver {
 public:
  // Fails if the sizes disagree, H is not symmetric positive definite, a
  // matrix holds a non-finite number, or the options are invalid.
  static Result<DenseQpSolver> create(const Eigen::MatrixXd& H, const Eigen::MatrixXd& G,
                                      const QpOptions& options = {});

  int num_variables() const { return n_; }
  int num_constraints() const { return m_; }

  // Solves for the given f (n) and b (m). warm_start lists row indices to try
  // as the initial working set (dependent or out-of-range rows are skipped).
  // Precondition: sizes match; finite entries.
  QpOutcome solve(const Eigen::VectorXd& f, const Eigen::VectorXd& b,
                  std::span<const int> warm_start = {});

  // The least-distance core, for callers that form d themselves (the
  // parametric fast path). After it, u() holds the minimiser; z is R^{-1}u - H^{-1}f.
  QpOutcome solve_least_distance(const Eigen::VectorXd& d, std::span<const int> warm_start = {});

  // Results of the last solve (meaningful when it returned kOptimal).
  const Eigen::VectorXd& z() const { return z_; }
  const Eigen::VectorXd& u() const { return u_; }
  // Multipliers of all m rows; zero outside the working set.
  Eigen::VectorXd lambda() const;
  // The final working set, sorted: linearly independent rows held active.
  std::vector<int> active_set() const;
  int iterations() const { return iterations_; }

  // R^{-1} (upper triangular), so that z = R^{-1} u - H^{-1} f.
  const Eigen::MatrixXd& r_inverse() const { return r_inv_; }
  // M = G R^{-1}.
  const Eigen::MatrixXd& m_matrix() const { return M_; }

 private:
  DenseQpSolver() = default;
  bool add_row(int j);  // false when j is dependent; fills dep_ then
  // Adds j whatever its pivot, with residual2 (|M_j - its projection on the
  // working rows|^2) as the pivot's square; false when there is no room.
  bool add_row_forced(int j, double residual2);
  void project_row(int j);               // tmp_ = L^{-1} W(A, j)
  void append_row(int j, double pivot);  // j joins with tmp_ and sqrt(pivot) as its row of L
  void remove_at(int pos);               // drops working-set entry pos, refactors
  void refactor_from(int pos);           // recomputes Cholesky rows pos..k-1
  // One solve's state between its steps: a dependent row waiting to enter
  // (singular), and the row that entered last with its violation.
  struct Pending {
    bool singular = false;
    int row = -1;
    double violation = 0.0;
    double lambda = 0.0;
    int last_added = -1;
    double last_violation = 0.0;
  };
  // The steps of solve_least_distance; each returns the outcome when the
  // solve ends there, nullopt to go on.
  std::optional<QpOutcome> dependent_step(Pending* p);
  std::optional<QpOutcome> working_set_step(const Eigen::VectorXd& d, Pending* p);
  std::optional<QpOutcome> enter_worst_row(const Eigen::VectorXd& d, Pending* p);
  // Whether the point the solve ends on holds every row within
  // infeasibility_tol (kOptimal requires it).
  bool holds_every_row() const;
  double w_entry(int i, int j) const { return gram_ ? W_(i, j) : Mr_.row(i).dot(Mr_.row(j)); }
  void solve_working(Eigen::Ref<Eigen::VectorXd> rhs_to_sol) const;  // (L L') x = rhs in place

  int n_ = 0, m_ = 0;
  QpOptions options_;
  Eigen::MatrixXd r_inv_;  // n x n
  Eigen::MatrixXd h_inv_;  // n x n
  Eigen::MatrixXd M_;      // m x n, column-major for M u
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Mr_;  // rows contiguous
  bool gram_ = true;
  Eigen::MatrixXd W_;         // M M' (m x m), the dual Hessian, if gram_
  Eigen::VectorXd norm2_;     // |M_i|^2
  Eigen::VectorXd inv_norm_;  // 1/|M_i| (1 for zero rows)

  // Workspace.
  int k_ = 0;                                   // working-set size
  std::vector<int> ws_;                         // working set, capacity n
  std::vector<char> in_ws_;                     // m flags
  Eigen::MatrixXd L_;                           // n x n, lower Cholesky factor of M_A M_A'
  Eigen::VectorXd lam_, lam_star_, tmp_, dep_;  // capacity n (dep_: n+1)
  Eigen::VectorXd u_, z_, mu_, d_, rhs_;
  int iterations_ = 0;
};

}  // namespace flatmpc::index
