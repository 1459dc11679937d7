#include "flatmpc/index/qp_solver.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>

namespace flatmpc::index {

Status QpOptions::is_valid() const {
  if (max_iterations < 1)
    return make_error(ErrorCode::kInvalidArgument, "max_iterations must be >= 1");
  if (!(primal_tol > 0 && primal_tol < 1))
    return make_error(ErrorCode::kInvalidArgument, "primal_tol must be in (0, 1)");
  if (!(dual_tol > 0 && dual_tol < 1))
    return make_error(ErrorCode::kInvalidArgument, "dual_tol must be in (0, 1)");
  if (bland_after < 0) return make_error(ErrorCode::kInvalidArgument, "bland_after must be >= 0");
  if (!(infeasibility_tol >= primal_tol && infeasibility_tol < 1))
    return make_error(ErrorCode::kInvalidArgument, "infeasibility_tol must be in [primal_tol, 1)");
  if (!(singular_tol > 0 && singular_tol < 1))
    return make_error(ErrorCode::kInvalidArgument, "singular_tol must be in (0, 1)");
  return Ok{};
}

const char* to_string(QpOutcome outcome) {
  switch (outcome) {
    case QpOutcome::kOptimal:
      return "optimal";
    case QpOutcome::kInfeasible:
      return "infeasible";
    case QpOutcome::kIterationLimit:
      return "iteration_limit";
  }
  return "unknown";
}

Result<DenseQpSolver> DenseQpSolver::create(const Eigen::MatrixXd& H, const Eigen::MatrixXd& G,
                                            const QpOptions& options) {
  if (auto s = options.is_valid(); !s) return s.error();
  const Eigen::Index n = H.rows();
  if (n == 0 || H.cols() != n)
    return make_error(ErrorCode::kInvalidArgument, "H must be square and non-empty");
  if (G.cols() != n)
    return make_error(ErrorCode::kInvalidArgument, "G must have as many columns as H");
  if (!H.allFinite() || !G.allFinite())
    return make_error(ErrorCode::kInvalidArgument, "H and G must be finite");
  const double scale = std::max(1.0, H.cwiseAbs().maxCoeff());
  if ((H - H.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) {
    return make_error(ErrorCode::kInvalidArgument, "H must be symmetric");
  }
  Eigen::LLT<Eigen::MatrixXd> llt(H);
  if (llt.info() != Eigen::Success || llt.matrixL().toDenseMatrix().diagonal().minCoeff() <= 0) {
    return make_error(ErrorCode::kInvalidArgument, "H must be positive definite");
  }
  DenseQpSolver s;
  s.n_ = static_cast<int>(n);
  s.m_ = static_cast<int>(G.rows());
  s.options_ = options;
  const Eigen::MatrixXd R = llt.matrixU();
  s.r_inv_ = R.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(n, n));
  s.h_inv_ = s.r_inv_ * s.r_inv_.transpose();
  s.M_ = G * s.r_inv_;
  s.Mr_ = s.M_;
  s.gram_ = options.precompute_gram;
  if (s.gram_) s.W_ = s.M_ * s.M_.transpose();
  s.norm2_ = s.M_.rowwise().squaredNorm();
  s.inv_norm_.resize(s.m_);
  for (int i = 0; i < s.m_; ++i) {
    s.inv_norm_(i) = s.norm2_(i) > 0 ? 1.0 / std::sqrt(s.norm2_(i)) : 1.0;
  }
  s.ws_.assign(s.n_, -1);
  s.in_ws_.assign(s.m_, 0);
  s.L_ = Eigen::MatrixXd::Zero(n, n);
  s.lam_ = Eigen::VectorXd::Zero(n);
  s.lam_star_ = Eigen::VectorXd::Zero(n);
  s.tmp_ = Eigen::VectorXd::Zero(n);
  s.dep_ = Eigen::VectorXd::Zero(n);
  s.u_ = Eigen::VectorXd::Zero(n);
  s.z_ = Eigen::VectorXd::Zero(n);
  s.rhs_ = Eigen::VectorXd::Zero(n);
  s.mu_ = Eigen::VectorXd::Zero(s.m_);
  s.d_ = Eigen::VectorXd::Zero(s.m_);
  return s;
}

void DenseQpSolver::solve_working(Eigen::Ref<Eigen::VectorXd> x) const {
  const int k = k_;
  for (int i = 0; i < k; ++i) {
    double s = x(i);
    for (int l = 0; l < i; ++l) s -= L_(i, l) * x(l);
    x(i) = s / L_(i, i);
  }
  for (int i = k - 1; i >= 0; --i) {
    double s = x(i);
    for (int l = i + 1; l < k; ++l) s -= L_(l, i) * x(l);
    x(i) = s / L_(i, i);
  }
}

void DenseQpSolver::project_row(int j) {
  // tmp = L^{-1} W(A, j)
  for (int i = 0; i < k_; ++i) {
    double s = w_entry(ws_[i], j);
    for (int l = 0; l < i; ++l) s -= L_(i, l) * tmp_(l);
    tmp_(i) = s / L_(i, i);
  }
}

void DenseQpSolver::append_row(int j, double pivot) {
  const int k = k_;
  for (int l = 0; l < k; ++l) L_(k, l) = tmp_(l);
  L_(k, k) = std::sqrt(pivot);
  ws_[k] = j;
  in_ws_[j] = 1;
  lam_(k) = 0.0;
  ++k_;
}

bool DenseQpSolver::add_row_forced(int j, double residual2) {
  if (k_ == n_ || !(residual2 > 0.0)) return false;
  project_row(j);
  append_row(j, residual2);
  return true;
}

bool DenseQpSolver::add_row(int j) {
  const int k = k_;
  project_row(j);
  const double pivot = norm2_(j) - tmp_.head(k).squaredNorm();
  if (k == n_ || norm2_(j) == 0.0 || pivot <= options_.singular_tol * norm2_(j)) {
    // dep = L'^{-1} l: the coefficients of M_j in the working rows.
    for (int i = k - 1; i >= 0; --i) {
      double s = tmp_(i);
      for (int l = i + 1; l < k; ++l) s -= L_(l, i) * dep_(l);
      dep_(i) = s / L_(i, i);
    }
    return false;
  }
  append_row(j, pivot);
  return true;
}

void DenseQpSolver::refactor_from(int pos) {
  for (int i = pos; i < k_; ++i) {
    for (int j = 0; j <= i; ++j) {
      double s = w_entry(ws_[i], ws_[j]);
      for (int l = 0; l < j; ++l) s -= L_(i, l) * L_(j, l);
      if (j < i) {
        L_(i, j) = s / L_(j, j);
      } else {
        L_(i, i) = std::sqrt(std::max(s, std::numeric_limits<double>::min()));
      }
    }
  }
}

void DenseQpSolver::remove_at(int pos) {
  in_ws_[ws_[pos]] = 0;
  for (int i = pos; i + 1 < k_; ++i) {
    ws_[i] = ws_[i + 1];
    lam_(i) = lam_(i + 1);
  }
  --k_;
  refactor_from(pos);
}

QpOutcome DenseQpSolver::solve(const Eigen::VectorXd& f, const Eigen::VectorXd& b,
                               std::span<const int> warm_start) {
  rhs_.noalias() = r_inv_.transpose() * f;  // R^{-T} f
  d_ = b;
  d_.noalias() += M_ * rhs_;
  const QpOutcome outcome = solve_least_distance(d_, warm_start);
  z_.noalias() = r_inv_ * (u_ - rhs_);
  return outcome;
}

QpOutcome DenseQpSolver::solve_least_distance(const Eigen::VectorXd& d,
                                              std::span<const int> warm_start) {
  for (int i = 0; i < k_; ++i) in_ws_[ws_[i]] = 0;
  k_ = 0;
  for (int j : warm_start) {
    if (j >= 0 && j < m_ && !in_ws_[j] && k_ < n_) add_row(j);
  }
  lam_.head(k_).setZero();
  iterations_ = 0;
  Pending pending;
  while (iterations_ < options_.max_iterations) {
    const std::optional<QpOutcome> done =
        pending.singular ? dependent_step(&pending) : working_set_step(d, &pending);
    if (done)
      return *done != QpOutcome::kOptimal || holds_every_row() ? *done : QpOutcome::kIterationLimit;
  }
  return QpOutcome::kIterationLimit;
}

// Every optimal exit leaves u_ and mu_ = d - M u_ from the last
// enter_worst_row. The rows outside the working set were checked there; the
// working set's own rows hold only as well as its factor: a row forced in
// with a pivot of 1e-11 left points 1e-4 outside the set, with multipliers
// of 1e14, where no point holds every row (sv_5_3 store, issue 27).
bool DenseQpSolver::holds_every_row() const {
  for (int i = 0; i < k_; ++i) {
    const int j = ws_[i];
    if (!(mu_(j) * inv_norm_(j) >= -options_.infeasibility_tol)) return false;  // NaN too
  }
  return true;
}

// M_pending = sum_i dep_i M_{ws_i}: moves along the dual null-space
// direction (lam_A -= t dep, lam_pending = t) until a multiplier hits 0,
// and swaps that row for the pending one.
std::optional<QpOutcome> DenseQpSolver::dependent_step(Pending* p) {
  const double ref = std::sqrt(norm2_(p->row));
  double t = std::numeric_limits<double>::infinity();
  int block = -1;
  for (int i = 0; i < k_; ++i) {
    if (dep_(i) * std::sqrt(norm2_(ws_[i])) > 1e-12 * ref) {
      t = std::min(t, lam_(i) / dep_(i));
    }
  }
  // Among the rows that block first (ties are common at t = 0), swap out
  // the one with the largest coefficient: the pending row then enters
  // with the best-conditioned pivot.
  // Under Bland's rule the lowest row id leaves instead.
  const bool bland = iterations_ >= options_.bland_after;
  double best_weight = 0.0;
  for (int i = 0; i < k_; ++i) {
    const double weight = dep_(i) * std::sqrt(norm2_(ws_[i]));
    if (weight > 1e-12 * ref && lam_(i) / dep_(i) <= t + 1e-12 * (1.0 + t)) {
      if (bland ? (block < 0 || ws_[i] < ws_[block]) : weight > best_weight) {
        best_weight = weight;
        block = i;
      }
    }
  }
  ++iterations_;
  if (block < 0) {
    // A dual ray: the QP is infeasible, unless the violation that led
    // here is round-off at an (over-determined) optimal vertex, or the
    // ray is no certificate (M_pending is not in the span after all).
    if (p->violation >= -options_.infeasibility_tol) return QpOutcome::kOptimal;
    rhs_ = Mr_.row(p->row).transpose();
    for (int i = 0; i < k_; ++i) rhs_.noalias() -= dep_(i) * Mr_.row(ws_[i]).transpose();
    if (rhs_.norm() <= 1e-8 * ref) {
      u_.setZero();
      return QpOutcome::kInfeasible;
    }
    // Not a certificate: the row is independent of the working set, only
    // nearly dependent (a pivot under singular_tol). It enters with that
    // small pivot, the exact residual's, as leaving it out would find it
    // again at once and loop to the iteration limit. With no room for it
    // the outcome is unknown now, not after max_iterations.
    if (!add_row_forced(p->row, rhs_.squaredNorm())) return QpOutcome::kIterationLimit;
    lam_(k_ - 1) = p->lambda;
    p->singular = false;
    return std::nullopt;
  }
  lam_.head(k_) -= t * dep_.head(k_);
  lam_(block) = 0.0;
  p->lambda += t;
  remove_at(block);
  // With nearly dependent working rows the pending row can still look
  // dependent; add_row() then left its new coefficients in dep_, and the
  // next step along the new null-space direction removes another row.
  if (add_row(p->row)) {
    lam_(k_ - 1) = p->lambda;
    p->singular = false;
  }
  return std::nullopt;
}

// The multipliers of the working set at d: a row whose multiplier would
// turn negative leaves (a partial step); else the point is the working
// set's and the most violated row enters.
std::optional<QpOutcome> DenseQpSolver::working_set_step(const Eigen::VectorXd& d, Pending* p) {
  for (int i = 0; i < k_; ++i) lam_star_(i) = -d(ws_[i]);
  solve_working(lam_star_.head(k_));
  double t = 1.0;
  int block = -1;
  const bool bland = iterations_ >= options_.bland_after;
  for (int i = 0; i < k_; ++i) {
    if (lam_star_(i) * std::sqrt(norm2_(ws_[i])) < -options_.dual_tol) {
      const double ti = lam_(i) / (lam_(i) - lam_star_(i));
      if (ti < t || (bland && ti == t && block >= 0 && ws_[i] < ws_[block])) {
        t = ti;
        block = i;
      }
    }
  }
  if (block < 0) return enter_worst_row(d, p);
  // The row that just entered leaving at once, with no step, means its
  // violation was round-off: the previous point is optimal.
  const bool bounce = ws_[block] == p->last_added && t == 0.0;
  lam_.head(k_) += t * (lam_star_.head(k_) - lam_.head(k_));
  lam_(block) = 0.0;
  remove_at(block);
  ++iterations_;
  if (bounce && p->last_violation >= -options_.infeasibility_tol) return QpOutcome::kOptimal;
  return std::nullopt;
}

// At the working set's point: optimal when no row is violated, else the
// most violated row enters (after bland_after changes, the first violated
// one: Bland's rule cannot cycle on degenerate vertices).
std::optional<QpOutcome> DenseQpSolver::enter_worst_row(const Eigen::VectorXd& d, Pending* p) {
  lam_.head(k_) = lam_star_.head(k_);
  u_.setZero();
  for (int i = 0; i < k_; ++i) u_.noalias() -= lam_(i) * Mr_.row(ws_[i]).transpose();
  mu_ = d;
  mu_.noalias() -= M_ * u_;
  const bool bland = iterations_ >= options_.bland_after;
  int worst = -1;
  double worst_val = -options_.primal_tol;
  for (int j = 0; j < m_; ++j) {
    if (in_ws_[j]) continue;
    const double v = mu_(j) * inv_norm_(j);
    if (v < worst_val) {
      worst_val = v;
      worst = j;
      if (bland) break;
    }
  }
  if (worst < 0) return QpOutcome::kOptimal;
  ++iterations_;
  p->last_added = worst;
  p->last_violation = worst_val;
  if (!add_row(worst)) {
    // A dependent row missing by round-off only: the point is optimal
    // (swapping rows here could cycle between near-parallel rows).
    if (worst_val >= -options_.infeasibility_tol) return QpOutcome::kOptimal;
    p->singular = true;
    p->row = worst;
    p->violation = worst_val;
    p->lambda = 0.0;
  }
  return std::nullopt;
}

Eigen::VectorXd DenseQpSolver::lambda() const {
  Eigen::VectorXd out = Eigen::VectorXd::Zero(m_);
  for (int i = 0; i < k_; ++i) out(ws_[i]) = lam_(i);
  return out;
}

std::vector<int> DenseQpSolver::active_set() const {
  std::vector<int> out(ws_.begin(), ws_.begin() + k_);
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace flatmpc::index
