#include "flatmpc/partition/lp.hpp"

#include <glpk.h>

#include <cmath>
#include <mutex>

namespace flatmpc::partition {
namespace {

// Shortfall of a Chebyshev centre's achieved radius against the LP's radius
// variable above which the proximal answer is not trusted.
constexpr double kChebyshevSlack = 1e-9;
constexpr double kRefineBelow = 1e-6;

// GLPK's simplex, the fallback for the rare degenerate LPs on which the
// proximal method fails: the dual simplex with tight tolerances, then the
// primal one with GLPK's own. Slower (about 0.1 ms). Each run is bounded in
// iterations (never in time, so the answer does not depend on the machine's
// load): with the tight tolerances the dual simplex was seen to cycle for
// ever on one LP of the Np = 4 partition (a stalled build); an LP that hits
// the bound is kFailed, which the explorer answers conservatively.
// lambda: the multipliers of A y <= b at the optimum (c + A'lambda = 0 up to
// round-off), for the caller's proof of optimality.
LpOutcome glpk_minimize(const Eigen::VectorXd& c, const Eigen::MatrixXd& A,
                        const Eigen::VectorXd& b, Eigen::VectorXd* y, double* value,
                        Eigen::VectorXd* lambda) {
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
    // Bounded by iterations only: a time limit would make the result depend
    // on how busy the machine is, and the store must not.
    parm.it_lim = 50 * (m + n) + 1000;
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
      // GLPK's row duals are <= 0 on upper bounds of a minimisation.
      lambda->resize(m);
      for (int i = 0; i < m; ++i) (*lambda)(i) = std::max(0.0, -glp_get_row_dual(lp, i + 1));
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
  return minimize_by_simplex(c, b);
}

LpOutcome LpSolver::minimize_by_simplex(const Eigen::VectorXd& c, const Eigen::VectorXd& b) {
  // GLPK keeps global state; one solve at a time.
  static std::mutex glpk_mutex;
  std::lock_guard<std::mutex> lock(glpk_mutex);
  gap_ = 0.0;  // without an enclosure: a vertex, exact up to GLPK's tolerances
  Eigen::VectorXd lambda;
  const LpOutcome out = glpk_minimize(c, A_, b, &y_, &value_, &lambda);
  if (out == LpOutcome::kOptimal && !y_.allFinite()) return LpOutcome::kFailed;
  if (out != LpOutcome::kOptimal || lo_.size() != c.size()) return out;
  // With an enclosure GLPK's optimum gets a proven gap like the proximal
  // method's, from its multipliers: on nearly parallel rows its dual simplex
  // once ended "optimal" at a vertex 0.195 short of the maximum (a bounding
  // box that left out part of its region: a hole in the sv_5_3 store). The
  // gap is not held to a tolerance: with multipliers of 1e4 the proof is
  // loose by 1e-6 at an exact vertex, and every caller decides on
  // value() - gap(), which a loose gap only makes conservative.
  gap_ = std::max(0.0, value_ - dual_bound(c, b, lambda));
  return out;
}

void LpSolver::set_enclosure(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  lo_ = lo;
  hi_ = hi;
}

double LpSolver::dual_bound(const Eigen::VectorXd& c, const Eigen::VectorXd& b,
                            const Eigen::VectorXd& lambda) const {
  if (lo_.size() != c.size()) return -INFINITY;
  const Eigen::VectorXd r = c + A_.transpose() * lambda;
  double bound = -lambda.dot(b);
  for (Eigen::Index i = 0; i < r.size(); ++i) bound += std::min(r(i) * lo_(i), r(i) * hi_(i));
  return bound;
}

double LpSolver::ray_to_boundary(const Eigen::VectorXd& b, const Eigen::VectorXd& y,
                                 const Eigen::VectorXd& dir) const {
  const Eigen::VectorXd rate = A_ * dir, slack = b - A_ * y;
  const double tiny = 1e-9 * dir.norm();
  double t = INFINITY;
  for (Eigen::Index j = 0; j < rate.size(); ++j) {
    if (rate(j) > tiny) t = std::min(t, std::max(0.0, slack(j)) / rate(j));
  }
  return std::isfinite(t) ? t : 0.0;
}

LpOutcome LpSolver::proximal(const Eigen::VectorXd& c, const Eigen::VectorXd& b,
                             const Eigen::VectorXd& y0) {
  y_ = y0;
  qp_solves_ = 0;
  gap_ = INFINITY;
  warm_.clear();
  double settled_bound = INFINITY;  // the gap bound of y_ when y_ is a step's answer on one face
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
    // A non-finite point is no answer (round-off in a breakdown of the
    // factor once gave NaN, which a coverage probe then took for a state).
    if (o != index::QpOutcome::kOptimal || !qp_.z().allFinite()) return LpOutcome::kFailed;
    const Eigen::VectorXd dir = qp_.z() - y_;
    const double step = dir.cwiseAbs().maxCoeff();
    y_ = qp_.z();
    std::vector<int> active = qp_.active_set();
    const bool same_face = it > 0 && active == warm_;
    warm_ = std::move(active);
    // The step's optimality condition, c + rho (y+ - y) + A'lambda = 0 with
    // lambda >= 0, makes y+ optimal for a cost rho |y+ - y| away from c, so
    // its objective is within rho * step * diameter of the LP's optimum.
    // With an enclosure that bound is proven from the multipliers (above);
    // without one the diameter is estimated from |y|. On an unchanged face
    // the bound is the stopping test (round-off keeps the step at a few 1e-9
    // on nearly parallel rows, so it never reaches 0).
    const double diameter =
        2.0 * std::sqrt(static_cast<double>(y_.size())) * std::max(1.0, y_.cwiseAbs().maxCoeff());
    const double estimate = options_.rho * step * diameter;
    const bool proven = lo_.size() == c.size();
    const double bound =
        proven ? std::max(0.0, c.dot(y_) - dual_bound(c, b, qp_.lambda().cwiseMax(0.0))) : estimate;
    if ((proven || same_face) && bound <= options_.gap_tol) {
      value_ = c.dot(y_);
      gap_ = bound;
      return LpOutcome::kOptimal;
    }
    // On an unchanged face the proximal step only moves by |c along the
    // face| / rho, which crawls where c is nearly normal to a long edge (a
    // fifth of the builder's LPs took over 60 such steps). The objective is
    // linear, so going on in the step's direction to the first row it meets
    // is as good a step as any, and ends the crawl. A step of round-off size
    // is not followed: its direction is noise.
    const bool crawling = same_face && estimate > 10.0 * options_.gap_tol;
    if (proven && same_face && !crawling) {
      // Stalled: the next step would repeat this one. At a degenerate vertex
      // the QP may hold a point just outside a row it could not add (within
      // its infeasibility_tol): the proven bound says how far from optimal
      // that leaves the answer. Good enough, it is answered with that gap;
      // else it fails now rather than after max_outer identical steps.
      if (bound > options_.certified_gap_tol) return LpOutcome::kFailed;
      value_ = c.dot(y_);
      gap_ = bound;
      return LpOutcome::kOptimal;
    }
    settled_bound = same_face && !crawling ? bound : INFINITY;
    if (crawling) y_ += ray_to_boundary(b, y_, dir) * dir;
  }
  // Out of steps. On nearly parallel rows the QP's round-off keeps the step
  // at 1e-8..1e-7, so the tight test above may never pass although y is
  // optimal to within the bound: y is then answered with that bound in gap(),
  // which callers add to their decisions. Otherwise y need not be optimal
  // (taking it as the optimum once dropped facets and shrank boxes): the
  // caller retries, then asks GLPK.
  if (settled_bound <= options_.loose_gap_tol) {
    value_ = c.dot(y_);
    gap_ = settled_bound;
    return LpOutcome::kOptimal;
  }
  return LpOutcome::kFailed;
}

ChebyshevBall chebyshev_ball(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                             const Eigen::VectorXd& hint, double radius_cap,
                             const Eigen::VectorXd* lo, const Eigen::VectorXd* hi) {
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
  if (lo && hi) {
    // An optimum with radius >= 0 has its centre in the set; one with a
    // negative radius means the set is empty, which any answer's achieved
    // radius (below) then says too.
    Eigen::VectorXd elo(n + 1), ehi(n + 1);
    elo << *lo, 0.0;
    ehi << *hi, radius_cap;
    lp.value().set_enclosure(elo, ehi);
  }
  Eigen::VectorXd c = Eigen::VectorXd::Zero(n + 1), y0(n + 1);
  c(n) = -1.0;
  y0 << hint, 0.0;
  const LpOutcome o = lp.value().minimize(c, bb, y0);
  if (o != LpOutcome::kOptimal) return ball;
  ball.ok = true;
  ball.center = lp.value().y().head(n);
  // The radius actually achieved at this center (robust to LP round-off).
  ball.radius = (b - A * ball.center).minCoeff();
  // On nearly parallel rows (multipliers of 1e6) the proximal answer can be
  // off by more than a thin region's radius: a centre outside the set while
  // the region is 1e-7 thick. When the achieved radius falls short of the
  // LP's own and either could be a thin region's (below kRefineBelow), the
  // simplex decides, and the better centre is kept. (Thicker regions are
  // full-dimensional either way; far emptier sets are empty either way.)
  const double lp_radius = lp.value().y()(n);
  if (ball.radius < lp_radius - kChebyshevSlack && ball.radius < kRefineBelow &&
      lp_radius > -kRefineBelow) {
    if (lp.value().minimize_by_simplex(c, bb) == LpOutcome::kOptimal) {
      const Eigen::VectorXd centre = lp.value().y().head(n);
      const double radius = (b - A * centre).minCoeff();
      if (radius > ball.radius) {
        ball.center = centre;
        ball.radius = radius;
      }
    }
  }
  return ball;
}

}  // namespace flatmpc::partition
