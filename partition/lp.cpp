#include "flatmpc/partition/lp.hpp"

#include <glpk.h>

#include <cmath>
#include <mutex>

namespace flatmpc::partition {
namespace {

// GLPK's simplex, the fallback for the rare degenerate LPs on which the
// proximal method fails: the dual simplex with tight tolerances, then the
// primal one with GLPK's own. Slower (about 0.1 ms). Each run is bounded in
// iterations and time: with the tight tolerances the dual simplex was seen
// to run for ever on one LP of the Np = 4 partition (a stalled build); an
// LP that hits a bound is kFailed, which the explorer answers
// conservatively.
LpOutcome glpk_minimize(const Eigen::VectorXd& c, const Eigen::MatrixXd& A,
                        const Eigen::VectorXd& b, Eigen::VectorXd* y, double* value) {
  const int m = static_cast<int>(A.rows()), n = static_cast<int>(A.cols());
  glp_prob* lp = glp_create_prob();
  glp_set_obj_dir(lp, GLP_MIN);
  glp_add_rows(lp, m);
  glp_add_cols(lp, n);
  for (int i = 0; i < m; ++i) glp_set_row_bnds(lp, i + 1, GLP_UP, 0.0, b(i));
  for (int j = 0; j < n; ++j) {
    glp_set_col_bnds(lp, j + 1, GLP_FR, 0.0, 0.0);
    glp_set_obj_coef(lp, j + 1, c(j));
  }
  std::vector<int> ia(1), ja(1);
  std::vector<double> ar(1);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      if (A(i, j) == 0.0) continue;
      ia.push_back(i + 1);
      ja.push_back(j + 1);
      ar.push_back(A(i, j));
    }
  }
  glp_load_matrix(lp, static_cast<int>(ia.size()) - 1, ia.data(), ja.data(), ar.data());
  LpOutcome out = LpOutcome::kFailed;
  for (int attempt = 0; attempt < 2 && out == LpOutcome::kFailed; ++attempt) {
    glp_smcp parm;
    glp_init_smcp(&parm);
    parm.msg_lev = GLP_MSG_OFF;
    parm.it_lim = 50 * (m + n) + 1000;
    parm.tm_lim = 2000;  // ms
    if (attempt == 0) {
      parm.meth = GLP_DUALP;
      parm.tol_bnd = 1e-10;  // thin regions are narrower than the default 1e-7
      parm.tol_dj = 1e-10;
    } else {
      parm.meth = GLP_PRIMAL;
      glp_std_basis(lp);
    }
    if (glp_simplex(lp, &parm) != 0) continue;  // a bound hit, or a singular basis
    const int status = glp_get_status(lp);
    if (status == GLP_OPT) {
      y->resize(n);
      for (int j = 0; j < n; ++j) (*y)(j) = glp_get_col_prim(lp, j + 1);
      *value = glp_get_obj_val(lp);
      out = LpOutcome::kOptimal;
    } else if (status == GLP_NOFEAS) {
      out = LpOutcome::kInfeasible;
    }
  }
  glp_delete_prob(lp);
  // GLPK keeps an environment per thread until glp_free_env(); the builder's
  // worker threads end without one, which LeakSanitizer reports. The
  // fallback is rare, so the environment is freed after every use.
  glp_free_env();
  return out;
}

}  // namespace

index::Result<LpSolver> LpSolver::create(const Eigen::MatrixXd& A, const LpOptions& options) {
  index::QpOptions qo;
  qo.precompute_gram = false;
  // Region rows are often nearly parallel: a coarser dependency test keeps
  // the working set well conditioned, which the LP's answers tolerate.
  qo.singular_tol = options.singular_tol;
  const Eigen::Index n = A.cols();
  auto s = index::DenseQpSolver::create(options.rho * Eigen::MatrixXd::Identity(n, n), A, qo);
  if (!s) return s.error();
  LpSolver lp(std::move(s).value(), options);
  lp.A_ = A;
  return lp;
}

LpOutcome LpSolver::minimize(const Eigen::VectorXd& c, const Eigen::VectorXd& b,
                             const Eigen::VectorXd& y0) {
  // A proximal solve that is not optimal is retried: the builder's LPs are
  // feasible by construction, so "infeasible" there is round-off too.
  const LpOutcome first = proximal(c, b, y0);
  if (first == LpOutcome::kOptimal) return first;
  Eigen::VectorXd relaxed = b;
  for (Eigen::Index i = 0; i < b.size(); ++i) {
    relaxed(i) += options_.tie_break * (0.5 + 0.5 * static_cast<double>((i * 7919) % 101) / 101.0);
  }
  const int solves = qp_solves_;
  const LpOutcome second = proximal(c, relaxed, y0);
  qp_solves_ += solves;
  if (second == LpOutcome::kOptimal) return second;
  ++fallbacks_;
  // GLPK keeps global state; one solve at a time.
  static std::mutex glpk_mutex;
  std::lock_guard<std::mutex> lock(glpk_mutex);
  return glpk_minimize(c, A_, b, &y_, &value_);
}

LpOutcome LpSolver::proximal(const Eigen::VectorXd& c, const Eigen::VectorXd& b,
                             const Eigen::VectorXd& y0) {
  y_ = y0;
  qp_solves_ = 0;
  warm_.clear();
  for (int it = 0; it < options_.max_outer; ++it) {
    f_ = c - options_.rho * y_;
    index::QpOutcome o = qp_.solve(f_, b, warm_);
    ++qp_solves_;
    // Degenerate vertices can make the active-set method cycle from a warm
    // start; a cold start takes another path.
    if (o == index::QpOutcome::kIterationLimit && !warm_.empty()) {
      o = qp_.solve(f_, b);
      ++qp_solves_;
    }
    if (o == index::QpOutcome::kInfeasible) return LpOutcome::kInfeasible;
    if (o != index::QpOutcome::kOptimal) return LpOutcome::kFailed;
    const double step = (qp_.z() - y_).cwiseAbs().maxCoeff();
    y_ = qp_.z();
    std::vector<int> active = qp_.active_set();
    const bool same_face = it > 0 && active == warm_;
    warm_ = std::move(active);
    // Round-off in z is about 1e-16 |f| / rho, so a step is only measured
    // relative to that scale; on an unchanged face a tiny step is the end.
    if (same_face && step <= options_.step_tol * std::max(1.0, y_.cwiseAbs().maxCoeff())) break;
  }
  value_ = c.dot(y_);
  return LpOutcome::kOptimal;
}

ChebyshevBall chebyshev_ball(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                             const Eigen::VectorXd& hint, double radius_cap) {
  const Eigen::Index m = A.rows(), n = A.cols();
  Eigen::MatrixXd Ab(m + 1, n + 1);
  Eigen::VectorXd bb(m + 1);
  Ab.topLeftCorner(m, n) = A;
  Ab.topRightCorner(m, 1).setOnes();
  Ab.bottomRows(1).setZero();
  Ab(m, n) = 1.0;  // radius <= cap keeps the LP bounded
  bb.head(m) = b;
  bb(m) = radius_cap;
  ChebyshevBall ball;
  auto lp = LpSolver::create(Ab);
  if (!lp) return ball;
  Eigen::VectorXd c = Eigen::VectorXd::Zero(n + 1), y0(n + 1);
  c(n) = -1.0;
  y0 << hint, 0.0;
  const LpOutcome o = lp.value().minimize(c, bb, y0);
  if (o != LpOutcome::kOptimal) return ball;
  ball.ok = true;
  ball.center = lp.value().y().head(n);
  // The radius actually achieved at this center (robust to LP round-off).
  ball.radius = (b - A * ball.center).minCoeff();
  return ball;
}

}  // namespace flatmpc::partition
