#include "flatmpc/index/active_set_law.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>

#include "flatmpc/index/qp_solver.hpp"

namespace flatmpc::index {
namespace {

// Relative size below which a pivot of M_A M_A' marks dependent rows; equal
// to the online solver's default so that both agree on LICQ.
constexpr double kSingularTol = 1e-11;
// A row whose x-coefficients are below this (relative to the problem's
// scale) is constant.
constexpr double kConstantRowTol = 1e-10;
// Relative residual below which a row is in the span of the active rows.
constexpr double kStructuralTol = 1e-12;
// Growth of round-off (in units of the plan's size) above which an active
// set's plan is solved again in extended precision.
constexpr double kRoundOffGrowth = 1e6;
// Perturbation coefficients below this are zero in the lexicographic test.
constexpr double kLexZeroTol = 1e-9;

// The active rows' [G_A S_A]' factored, and (I - QQ') [G_j S_j]' for the
// rows j marked in take (column at_col[j], -1 for the others; none when no
// row is active): a row whose residual vanishes lies in the span of the
// active rows. Only the marked rows, since a load wants 12 rows of 72.
struct ActiveSpan {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr;
  Eigen::MatrixXd residual;
  std::vector<int> at_col;
};

ActiveSpan active_span(const CondensedMpqp& q, const Eigen::MatrixXd& ext_all,
                       std::span<const int> active, const std::vector<char>& take) {
  const auto k = static_cast<Eigen::Index>(active.size());
  const Eigen::Index n = ext_all.rows();
  Eigen::MatrixXd ext(n, k);
  for (Eigen::Index i = 0; i < k; ++i) {
    ext.col(i) << q.G.row(active[i]).transpose(), q.S.row(active[i]).transpose();
  }
  ActiveSpan out{Eigen::HouseholderQR<Eigen::MatrixXd>(ext), {}, std::vector<int>(take.size(), -1)};
  if (k == 0) return out;
  int cols = 0;
  for (std::size_t j = 0; j < take.size(); ++j) {
    if (take[j]) out.at_col[j] = cols++;
  }
  out.residual.resize(n, cols);
  for (std::size_t j = 0; j < take.size(); ++j) {
    if (out.at_col[j] >= 0) out.residual.col(out.at_col[j]) = ext_all.col(j);
  }
  const Eigen::MatrixXd Q = out.qr.householderQ() * Eigen::MatrixXd::Identity(n, k);
  out.residual -= Q * (Q.transpose() * out.residual);
  return out;
}

// |a|. In the quadcopter's 6 dimensions by Eigen's fixed-size reduction, so
// that its stores keep their bytes (a dynamic-size norm sums in another
// order, and a last bit moved decides redundancy tests differently).
double row_norm(const ParamRow& a) {
  if (a.size() == kStateDim)
    return Eigen::Map<const Eigen::Matrix<double, 1, kStateDim>>(a.data()).norm();
  return a.norm();
}

}  // namespace

Result<MpqpMaps> MpqpMaps::create(const CondensedMpqp& q) {
  auto solver = DenseQpSolver::create(q.H, q.G);
  if (!solver) return solver.error();
  MpqpMaps maps;
  maps.mpqp_ = q;
  maps.m_ = q.num_constraints();
  maps.n_ = q.num_decisions();
  maps.nx_ = q.num_parameters();
  maps.r_inv_ = solver.value().r_inverse();
  maps.M_ = solver.value().m_matrix();
  maps.W_ = maps.M_ * maps.M_.transpose();
  maps.D_ = q.S + maps.M_ * maps.r_inv_.transpose() * q.F;
  maps.K_ = maps.r_inv_ * maps.r_inv_.transpose() * q.F;
  {  // H = R'R, M = G R^{-1}, D = S + M R^{-T} F, K = R^{-1} R^{-T} F, in long double
    using MatL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
    const Eigen::LLT<MatL> llt(q.H.cast<long double>());
    const MatL R = llt.matrixU();
    maps.r_inv_l_ = R.triangularView<Eigen::Upper>().solve(MatL::Identity(maps.n_, maps.n_));
    maps.m_l_ = q.G.cast<long double>() * maps.r_inv_l_;
  }
  maps.rtf_l_ = maps.r_inv_l_.transpose() * q.F.cast<long double>();
  maps.K_l_ = maps.r_inv_l_ * maps.rtf_l_;
  // A linear term f shifts the least-distance point: u = R (z + K x + k0),
  // k0 = H^{-1} f, so the rows hold M u <= w + G k0 + D x.
  const Eigen::VectorXd f = q.f.size() == maps.n_ ? q.f : Eigen::VectorXd::Zero(maps.n_);
  maps.k0_l_ = maps.r_inv_l_ * (maps.r_inv_l_.transpose() * f.cast<long double>());
  maps.k0_ = maps.k0_l_.cast<double>();
  maps.w_ = f.isZero(0.0) ? q.w : Eigen::VectorXd(q.w + q.G * maps.k0_);
  maps.m_scale_ = maps.r_inv_.cwiseAbs().maxCoeff() * maps.M_.cwiseAbs().maxCoeff();
  maps.ext_all_.resize(maps.n_ + maps.nx_, maps.m_);
  maps.ext_all_.topRows(maps.n_) = q.G.transpose();
  maps.ext_all_.bottomRows(maps.nx_) = q.S.transpose();
  maps.ext_norm_ = maps.ext_all_.colwise().norm().transpose();
  maps.domain_H_ = q.domain.H;
  maps.domain_h_ = q.domain.h;
  double scale = 1.0;
  for (int j = 0; j < maps.m_; ++j) scale = std::max(scale, maps.D_.row(j).norm());
  maps.zero_tol_ = kConstantRowTol * scale;
  return maps;
}

std::optional<ActiveSetLaw> MpqpMaps::plan_law(std::span<const int> active) const {
  Eigen::MatrixXd Lam;
  Eigen::VectorXd lam0, wA;
  return solve_plan(active, &Lam, &lam0, &wA);
}

std::optional<ActiveSetLaw> MpqpMaps::solve_plan(std::span<const int> active, Eigen::MatrixXd* Lam,
                                                 Eigen::VectorXd* lam0, Eigen::VectorXd* wA,
                                                 std::optional<ExtendedMultipliers>* ext) const {
  const int k = static_cast<int>(active.size());
  if (k > n_) return std::nullopt;
  for (int i = 0; i < k; ++i) {
    if (active[i] < 0 || active[i] >= m_ || (i > 0 && active[i] <= active[i - 1])) {
      return std::nullopt;
    }
  }
  ActiveSetLaw out;
  out.active.assign(active.begin(), active.end());
  Eigen::MatrixXd WAA(k, k), DA(k, nx_), MA(k, n_);
  wA->resize(k);
  for (int i = 0; i < k; ++i) {
    for (int l = 0; l < k; ++l) WAA(i, l) = W_(active[i], active[l]);
    DA.row(i) = D_.row(active[i]);
    MA.row(i) = M_.row(active[i]);
    (*wA)(i) = w_(active[i]);
  }
  Eigen::LLT<Eigen::MatrixXd> llt(WAA);
  double min_pivot = 1.0;  // the smallest relative pivot of W_AA's Cholesky factor
  if (k > 0) {
    if (llt.info() != Eigen::Success) return std::nullopt;
    const Eigen::MatrixXd L = llt.matrixL();
    for (int i = 0; i < k; ++i) {
      const double pivot = L(i, i) * L(i, i) / WAA(i, i);
      if (pivot <= kSingularTol) return std::nullopt;
      min_pivot = std::min(min_pivot, pivot);
    }
    out.w_inv = llt.solve(Eigen::MatrixXd::Identity(k, k));
  } else {
    out.w_inv.resize(0, 0);
  }
  // lambda_A(x) = Lam x + lam0;  u(x) = -M_A' lambda_A(x);  z = R^{-1} u - K x.
  *Lam = k > 0 ? Eigen::MatrixXd(-out.w_inv * DA) : Eigen::MatrixXd(0, nx_);
  *lam0 = k > 0 ? Eigen::VectorXd(-out.w_inv * *wA) : Eigen::VectorXd(0);
  // z = R^{-1} u - K x - k0.
  out.Fz = -r_inv_ * MA.transpose() * *Lam - K_;
  out.fz = -r_inv_ * MA.transpose() * *lam0 - k0_;
  // Its round-off grows with the multipliers' size and the pivots'
  // smallness against the plan's own size. Where that growth is large (20 %
  // of the paper's regions, nearly all with 5 to 9 active rows), the plan is
  // solved again in extended precision (long double: 64-bit significands on
  // x86-64) from the problem's data, refined once, as the C export solves
  // it at run time with refinement. In the paper's 9-row regions the law's
  // coefficients reach 6e5, and the double plan's first move was up to 6e-7
  // off at interior points; 4.5e-10 now, the rounding of such coefficients.
  // The half-spaces of such a set are formed from the extended multipliers
  // too (law()): a multiplier's row there sums terms up to 4e10 times its
  // unit-normalised value at Np = 5, so in double a facet shared by two
  // regions was placed differently by each, up to 1.8e-7 apart, and the
  // states between them were in no region (the last 4 holes of issue 27).
  const double lam_size =
      k > 0 ? std::max(Lam->cwiseAbs().maxCoeff(), lam0->cwiseAbs().maxCoeff()) : 0.0;
  const double plan_size =
      std::max({out.Fz.cwiseAbs().maxCoeff(), out.fz.cwiseAbs().maxCoeff(), 1.0});
  if (k == 0 || lam_size * m_scale_ / (min_pivot * plan_size) < kRoundOffGrowth) return out;
  MatL MAl(k, n_), SA(k, nx_), rhs(k, nx_ + 1);
  for (int i = 0; i < k; ++i) {
    MAl.row(i) = m_l_.row(active[i]);
    SA.row(i) = mpqp_.S.row(active[i]).cast<long double>();
  }
  rhs.leftCols(nx_) = -(SA + MAl * rtf_l_);  // -D_A, D = S + M R^{-T} F
  rhs.col(nx_) = -wA->cast<long double>();
  const Eigen::LLT<MatL> lltl(MAl * MAl.transpose());
  MatL X = lltl.solve(rhs);
  X += lltl.solve(rhs - MAl * (MAl.transpose() * X));
  const MatL U = -r_inv_l_ * (MAl.transpose() * X);
  out.Fz = (U.leftCols(nx_) - K_l_).cast<double>();
  out.fz = (U.col(nx_) - k0_l_).cast<double>();
  if (ext) *ext = ExtendedMultipliers{std::move(X), std::move(MAl)};
  return out;
}

std::optional<ActiveSetLaw> MpqpMaps::law(std::span<const int> active) const {
  return law(active, std::nullopt);
}

std::optional<ActiveSetLaw> MpqpMaps::law(std::span<const int> active,
                                          std::optional<std::span<const int>> rows_wanted) const {
  Eigen::MatrixXd Lam;
  Eigen::VectorXd lam0, wA;
  std::optional<ExtendedMultipliers> ext;
  std::optional<ActiveSetLaw> plan = solve_plan(active, &Lam, &lam0, &wA, &ext);
  if (!plan) return std::nullopt;
  ActiveSetLaw& out = *plan;
  const int k = static_cast<int>(active.size());

  add_cost(&out);

  // Candidate rows. Slack of row j: mu_j(x) = D_j x + w_j + W_jA lambda_A(x).
  const int rows = num_candidate_rows();
  out.rows.resize(rows, nx_);
  out.rhs.resize(rows);
  out.rhs_scale.resize(rows);
  out.constant.assign(rows, 0);
  std::vector<int> pos(m_, -1);
  for (int i = 0; i < k; ++i) pos[active[i]] = i;
  ParamRow a;
  // Rows whose (G_j, S_j) lie in the span of the active rows' (G_A, S_A)
  // have a slack that does not depend on x: w_j - a'w_A, computed from the
  // problem data directly. Deciding this structurally, rather than from the
  // x-coefficients below, avoids the round-off that (M_A M_A')^{-1} adds
  // when the active rows are nearly dependent (e.g. four facets of S_v
  // meeting at a vertex).
  const std::vector<char> wanted = wanted_rows(rows_wanted);
  std::vector<char> inactive_wanted(m_);
  for (int j = 0; j < m_; ++j) inactive_wanted[j] = wanted[j] && pos[j] < 0;
  const ActiveSpan span = active_span(mpqp_, ext_all_, active, inactive_wanted);
  Eigen::VectorXd wa_abs = wA.cwiseAbs();
  const Eigen::VectorXd lam0_scale =
      k > 0 ? Eigen::VectorXd(out.w_inv.cwiseAbs() * wa_abs) : Eigen::VectorXd(0);
  for (int j = 0; j < m_; ++j) {
    if (!wanted[j]) {
      out.rows.row(j).setZero();
      out.rhs(j) = 0.0;
      out.rhs_scale(j) = 0.0;
      continue;
    }
    double b, scale;
    // The size of x's coefficients at which the row counts as constant: for
    // a multiplier, lambda_j = -mu_j / s_j, with mu_j the slack of row j
    // under A without j and s_j = 1 / w_inv_jj its Schur pivot, so lambda_j
    // is constant exactly when that slack is. Testing lambda_j's own
    // coefficients instead amplified mu_j's round-off by 1 / s_j: where the
    // set without j called row j constant (a tie, handed to A by the
    // lexicographic rule), A called it a facet and cut its region in two,
    // and the other half belonged to no set (11 holes of the Np = 4 store).
    double zero = zero_tol_;
    if (span.at_col[j] >= 0 &&
        span.residual.col(span.at_col[j]).norm() <= kStructuralTol * ext_norm_(j)) {
      const Eigen::VectorXd coef = span.qr.solve(Eigen::VectorXd(ext_all_.col(j)));
      out.rows.row(j).setZero();
      out.rhs(j) = w_(j) - coef.dot(wA);
      out.rhs_scale(j) = std::abs(w_(j)) + coef.cwiseAbs().dot(wa_abs);
      out.constant[j] = 1;
      continue;
    }
    if (pos[j] >= 0) {  // lambda_j(x) >= 0  <=>  -Lam_j x <= lam0_j
      a = -Lam.row(pos[j]);
      b = lam0(pos[j]);
      scale = lam0_scale(pos[j]);
      zero = zero_tol_ * out.w_inv(pos[j], pos[j]);
    } else {  // mu_j(x) >= 0  <=>  -(D_j + W_jA Lam) x <= w_j + W_jA lam0
      Eigen::RowVectorXd WjA(k);
      for (int i = 0; i < k; ++i) WjA(i) = W_(j, active[i]);
      a = -(D_.row(j) + (k > 0 ? Eigen::RowVectorXd(WjA * Lam) : Eigen::RowVectorXd::Zero(nx_)));
      b = w_(j) + (k > 0 ? WjA.dot(lam0) : 0.0);
      scale = std::abs(w_(j)) + (k > 0 ? WjA.cwiseAbs().dot(lam0_scale) : 0.0);
    }
    if (ext) extended_row(*ext, j, pos[j], &a, &b);  // the same row, rounded once
    const double norm = row_norm(a);
    if (norm <= zero) {
      out.rows.row(j).setZero();
      out.rhs(j) = b;
      out.rhs_scale(j) = scale;
      out.constant[j] = 1;
    } else {
      out.rows.row(j) = a / norm;
      out.rhs(j) = b / norm;
      out.rhs_scale(j) = scale / norm;
    }
  }
  add_domain_rows(&out);
  return out;
}

void MpqpMaps::extended_row(const ExtendedMultipliers& ext, int j, int pos, ParamRow* a,
                            double* b) const {
  // As law()'s double rows, in long double, then rounded once.
  Eigen::Matrix<long double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxParameters + 1> row;
  if (pos >= 0) {
    row = ext.lam.row(pos);  // lambda_j(x) >= 0  <=>  -Lam_j x <= lam0_j
    row.head(nx_) = -row.head(nx_);
  } else {
    // mu_j(x) = D_j x + w_j + W_jA lambda_A(x), with D_j = S_j + M_j R^-T F
    // and W_jA = M_j M_A'.
    const auto mj = m_l_.row(j);
    const Eigen::Matrix<long double, 1, Eigen::Dynamic> wja = mj * ext.m_active.transpose();
    row = wja * ext.lam;
    row.head(nx_) += mpqp_.S.row(j).cast<long double>() + mj * rtf_l_;
    row.head(nx_) = -row.head(nx_);
    row(nx_) += static_cast<long double>(w_(j));
  }
  *a = row.head(nx_).cast<double>();
  *b = static_cast<double>(row(nx_));
}

std::vector<char> MpqpMaps::wanted_rows(std::optional<std::span<const int>> rows) const {
  std::vector<char> wanted(m_, rows ? 0 : 1);
  for (int id : rows.value_or(std::span<const int>{})) {
    if (id >= 0 && id < m_) wanted[id] = 1;
  }
  return wanted;
}

void MpqpMaps::add_cost(ActiveSetLaw* law) const {
  // Cost J = 1/2 z'Hz + (f + F x)'z + x'Yx with z = Fz x + fz.
  ActiveSetLaw& out = *law;
  const Eigen::MatrixXd& H = mpqp_.H;
  const Eigen::MatrixXd& F = mpqp_.F;
  Eigen::MatrixXd gamma = 0.5 * out.Fz.transpose() * H * out.Fz +
                          0.5 * (F.transpose() * out.Fz + out.Fz.transpose() * F) + mpqp_.Y;
  out.gamma = 0.5 * (gamma + gamma.transpose());
  out.alpha = out.Fz.transpose() * H * out.fz + F.transpose() * out.fz;
  out.beta = 0.5 * out.fz.dot(H * out.fz);
  if (mpqp_.f.size() == n_ && !mpqp_.f.isZero(0.0)) {
    out.alpha += out.Fz.transpose() * mpqp_.f;
    out.beta += mpqp_.f.dot(out.fz);
  }
}

void MpqpMaps::add_domain_rows(ActiveSetLaw* law) const {
  for (int r = 0; r < static_cast<int>(domain_h_.size()); ++r) {
    law->rows.row(m_ + r) = domain_H_.row(r);
    law->rhs(m_ + r) = domain_h_(r);
    law->rhs_scale(m_ + r) = std::abs(domain_h_(r));
  }
}

Eigen::VectorXd MpqpMaps::dependency(const ActiveSetLaw& law, int j) const {
  const int k = static_cast<int>(law.active.size());
  Eigen::VectorXd WAj(k);
  for (int i = 0; i < k; ++i) WAj(i) = W_(law.active[i], j);
  return law.w_inv * WAj;
}

bool MpqpMaps::depends_on(const ActiveSetLaw& law, int j) const {
  const int k = static_cast<int>(law.active.size());
  if (k == 0) return W_(j, j) == 0.0;
  if (k >= n_) return true;
  Eigen::VectorXd WAj(k);
  for (int i = 0; i < k; ++i) WAj(i) = W_(law.active[i], j);
  const double pivot = W_(j, j) - WAj.dot(law.w_inv * WAj);
  return pivot <= kSingularTol * W_(j, j);
}

bool MpqpMaps::lex_positive(const ActiveSetLaw& law, int id) const {
  if (id >= m_) return law.rhs(id) >= 0;  // domain rows are never perturbed
  const int k = static_cast<int>(law.active.size());
  // Coefficients of the row's slack on the perturbations eps_l, l in rows.
  std::vector<std::pair<int, double>> coef;
  const auto it = std::find(law.active.begin(), law.active.end(), id);
  if (it != law.active.end()) {
    const int i = static_cast<int>(it - law.active.begin());
    for (int l = 0; l < k; ++l) coef.emplace_back(law.active[l], -law.w_inv(i, l));
  } else {
    const Eigen::VectorXd a = dependency(law, id);
    coef.emplace_back(id, 1.0);
    for (int l = 0; l < k; ++l) coef.emplace_back(law.active[l], -a(l));
  }
  std::sort(coef.begin(), coef.end());
  double scale = 0.0;
  for (const auto& c : coef) scale = std::max(scale, std::abs(c.second));
  for (const auto& c : coef) {
    if (std::abs(c.second) > kLexZeroTol * scale) return c.second > 0;
  }
  return true;
}

}  // namespace flatmpc::index
