#include "box_feasibility.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <vector>

namespace flatmpc::index::internal {
namespace {

constexpr int kVars = kStateDim + 1;  // x and t
using Vec = Eigen::Matrix<double, kVars, 1>;

// The rows of the LP in (x, t): A x - t <= c, then x <= hi, then -x <= -lo.
struct Lp {
  const Eigen::MatrixXd& A;
  const Eigen::VectorXd& c;
  const StateVector& lo;
  const StateVector& hi;
  int rows() const { return static_cast<int>(A.rows()) + 2 * kStateDim; }
  Vec normal(int j) const {
    Vec n = Vec::Zero();
    const int m = static_cast<int>(A.rows());
    if (j < m) {
      n.head<kStateDim>() = A.row(j).transpose();
      n(kStateDim) = -1.0;
    } else if (j < m + kStateDim) {
      n(j - m) = 1.0;
    } else {
      n(j - m - kStateDim) = -1.0;
    }
    return n;
  }
  double rhs(int j) const {
    const int m = static_cast<int>(A.rows());
    if (j < m) return c(j);
    if (j < m + kStateDim) return hi(j - m);
    return -lo(j - m - kStateDim);
  }
};

// Weak duality: the rows of A weighed by y >= 0 (sum 1) hold nowhere in the
// box when min over the box of y'A x exceeds y'c by more than margin.
bool proves_empty(const Eigen::MatrixXd& A, const Eigen::VectorXd& c, const Eigen::VectorXd& y,
                  const StateVector& lo, const StateVector& hi, double margin) {
  const StateVector v = A.transpose() * y;
  double low = -y.dot(c);
  for (int k = 0; k < kStateDim; ++k) low += v(k) > 0 ? v(k) * lo(k) : v(k) * hi(k);
  return low > margin;
}

// The ratio test along d from y: the row not in the working set that
// blocks first (ties: the lowest row, Bland's rule), its step in *step; -1
// when none does.
int first_blocking_row(const Lp& lp, const std::vector<char>& in, const Vec& y, const Vec& d,
                       double* step) {
  int enter = -1;
  for (int j = 0; j < lp.rows(); ++j) {
    if (in[static_cast<std::size_t>(j)]) continue;
    const Vec n = lp.normal(j);
    const double rate = n.dot(d);
    if (rate <= 1e-12 * n.norm() * d.norm()) continue;
    const double a = std::max(lp.rhs(j) - n.dot(y), 0.0) / rate;
    if (enter < 0 || a < *step - 1e-14 * (1.0 + *step)) {
      *step = a;
      enter = j;
    }
  }
  return enter;
}

// The answer at the LP's optimum y (working rows work, multipliers mu): a
// point when t* <= margin, else emptiness when the multipliers prove it.
BoxFeasibility at_optimum(const Lp& lp, const Vec& y, const std::vector<int>& work,
                          const Eigen::VectorXd& mu, double margin) {
  BoxFeasibility out;
  const int m = static_cast<int>(lp.A.rows());
  out.worst = y(kStateDim);
  // In the box exactly (the steps leave it by round-off at most).
  out.point = y.head<kStateDim>().cwiseMax(lp.lo).cwiseMin(lp.hi);
  if (out.worst <= margin) {
    out.outcome = QpOutcome::kOptimal;
    return out;
  }
  Eigen::VectorXd weights = Eigen::VectorXd::Zero(m);
  for (std::size_t i = 0; i < work.size(); ++i) {
    const int j = work[i];
    if (j < m) weights(j) = std::max(mu(static_cast<Eigen::Index>(i)), 0.0);
  }
  if (proves_empty(lp.A, lp.c, weights, lp.lo, lp.hi, margin)) out.outcome = QpOutcome::kInfeasible;
  return out;
}

}  // namespace

BoxFeasibility box_feasibility(const Eigen::MatrixXd& A, const Eigen::VectorXd& c,
                               const StateVector& lo, const StateVector& hi,
                               const StateVector& start, double margin) {
  BoxFeasibility out;
  const Lp lp{A, c, lo, hi};
  const int m = static_cast<int>(A.rows());
  const int rows = lp.rows();
  Vec y;
  y.head<kStateDim>() = start.cwiseMax(lo).cwiseMin(hi);
  if (m == 0) {
    out.outcome = QpOutcome::kOptimal;
    out.point = y.head<kStateDim>();
    return out;
  }
  int top = 0;
  y(kStateDim) = -INFINITY;
  for (int j = 0; j < m; ++j) {
    const double v = A.row(j).dot(y.head<kStateDim>()) - c(j);
    if (v > y(kStateDim)) {
      y(kStateDim) = v;
      top = j;
    }
  }
  std::vector<int> work{top};
  std::vector<char> in(static_cast<std::size_t>(rows), 0);
  in[static_cast<std::size_t>(top)] = 1;
  const Vec g = Vec::Unit(kStateDim);  // minimise t
  const int max_iterations = 100 + 10 * rows;
  for (int it = 0; it < max_iterations; ++it) {
    const int k = static_cast<int>(work.size());
    Eigen::Matrix<double, kVars, Eigen::Dynamic> N(kVars, k);
    for (int i = 0; i < k; ++i) N.col(i) = lp.normal(work[static_cast<std::size_t>(i)]);
    const Eigen::HouseholderQR<Eigen::Matrix<double, kVars, Eigen::Dynamic>> qr(N);
    const Eigen::Matrix<double, kVars, kVars> Q = qr.householderQ();
    // Steepest descent of t within the face the working rows span.
    Vec d = Vec::Zero();
    for (int col = k; col < kVars; ++col) d -= Q.col(col) * Q.col(col).dot(g);
    if (d.norm() > 1e-12) {
      double step = INFINITY;
      const int enter = first_blocking_row(lp, in, y, d, &step);
      if (enter < 0) return out;  // unbounded below: round-off, unknown
      y += step * d;
      work.push_back(enter);
      in[static_cast<std::size_t>(enter)] = 1;
      continue;
    }
    // g lies in the span of the working rows: g + N mu = 0.
    const Eigen::VectorXd mu = qr.solve(-g);
    int leave = -1;
    for (int i = 0; i < k; ++i) {
      if (mu(i) < -1e-12 && (leave < 0 || work[static_cast<std::size_t>(i)] <
                                              work[static_cast<std::size_t>(leave)])) {
        leave = i;
      }
    }
    if (leave >= 0) {
      in[static_cast<std::size_t>(work[static_cast<std::size_t>(leave)])] = 0;
      work.erase(work.begin() + leave);
      continue;
    }
    return at_optimum(lp, y, work, mu, margin);
  }
  return out;
}

}  // namespace flatmpc::index::internal
