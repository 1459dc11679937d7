// The dense QP solver against the KKT conditions on random and deliberately
// degenerate problems (duplicate rows, more active rows than variables, weakly
// active constraints), infeasibility certified by construction (Farkas), and
// warm starts.
#include "flatmpc/index/qp_solver.hpp"

#include <gtest/gtest.h>

#include <random>

#include "qp_oracles.hpp"

namespace flatmpc {
namespace {

constexpr double kKktTol = 1e-9;

struct RandomQp {
  Eigen::MatrixXd H, G;
  Eigen::VectorXd f, b;
};

Eigen::MatrixXd random_spd(std::mt19937_64& rng, int n) {
  std::normal_distribution<double> nd(0, 1);
  Eigen::MatrixXd A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = nd(rng);
  return A.transpose() * A + 0.1 * Eigen::MatrixXd::Identity(n, n);
}

Eigen::MatrixXd random_matrix(std::mt19937_64& rng, int r, int c) {
  std::normal_distribution<double> nd(0, 1);
  Eigen::MatrixXd A(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) A(i, j) = nd(rng);
  return A;
}

// Feasible by construction: b = G z0 + s with s >= 0, some s exactly zero.
RandomQp random_feasible_qp(std::mt19937_64& rng, int n, int m) {
  RandomQp q;
  q.H = random_spd(rng, n);
  q.G = random_matrix(rng, m, n);
  q.f = 10 * random_matrix(rng, n, 1);
  const Eigen::VectorXd z0 = random_matrix(rng, n, 1);
  std::uniform_real_distribution<double> u(0, 1);
  q.b = q.G * z0;
  for (int i = 0; i < m; ++i) q.b(i) += (u(rng) < 0.3) ? 0.0 : u(rng);
  return q;
}

void expect_kkt(const RandomQp& q, index::DenseQpSolver& s, const std::string& what) {
  const testing::KktResiduals r = testing::kkt_residuals(q.H, q.f, q.G, q.b, s.z(), s.lambda());
  const double scale = std::max({1.0, q.f.cwiseAbs().maxCoeff(), q.b.cwiseAbs().maxCoeff()});
  EXPECT_LE(r.worst(), kKktTol * scale)
      << what << ": stationarity " << r.stationarity << " primal " << r.primal << " dual " << r.dual
      << " complementarity " << r.complementarity;
}

TEST(DenseQpSolver, RandomFeasibleQpsSatisfyKkt) {
  std::mt19937_64 rng(42);
  std::uniform_int_distribution<int> dim(1, 10), rows(1, 60);
  int active_total = 0;
  for (int t = 0; t < 400; ++t) {
    const int n = dim(rng), m = rows(rng);
    const RandomQp q = random_feasible_qp(rng, n, m);
    auto s = index::DenseQpSolver::create(q.H, q.G);
    ASSERT_TRUE(s.ok()) << s.error().message;
    ASSERT_EQ(s.value().solve(q.f, q.b), index::QpOutcome::kOptimal) << "trial " << t;
    expect_kkt(q, s.value(), "trial " + std::to_string(t));
    active_total += static_cast<int>(s.value().active_set().size());
  }
  EXPECT_GT(active_total, 400);  // the suite exercises active constraints
}

TEST(DenseQpSolver, DuplicateAndScaledRows) {
  std::mt19937_64 rng(5);
  for (int t = 0; t < 200; ++t) {
    RandomQp q = random_feasible_qp(rng, 4, 8);
    // Append exact duplicates and positively scaled copies of every row.
    const Eigen::MatrixXd G0 = q.G;
    const Eigen::VectorXd b0 = q.b;
    q.G.resize(24, 4);
    q.b.resize(24);
    q.G << G0, G0, 3.0 * G0;
    q.b << b0, b0, 3.0 * b0;
    auto s = index::DenseQpSolver::create(q.H, q.G);
    ASSERT_TRUE(s.ok());
    ASSERT_EQ(s.value().solve(q.f, q.b), index::QpOutcome::kOptimal) << "trial " << t;
    expect_kkt(q, s.value(), "trial " + std::to_string(t));
    // Oracle: the same solution as without the copies.
    auto plain = index::DenseQpSolver::create(q.H, G0);
    ASSERT_EQ(plain.value().solve(q.f, b0), index::QpOutcome::kOptimal);
    EXPECT_LE((s.value().z() - plain.value().z()).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(DenseQpSolver, MoreActiveRowsThanVariables) {
  // z* is a vertex where n + 4 constraints meet, and -(H z* + f) lies inside
  // their normal cone, so z* is the unique optimum.
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> pos(0.1, 1.0);
  for (int t = 0; t < 200; ++t) {
    const int n = 3, m = n + 4;
    RandomQp q;
    q.H = random_spd(rng, n);
    q.G = random_matrix(rng, m, n);
    const Eigen::VectorXd zstar = random_matrix(rng, n, 1);
    q.b = q.G * zstar;
    Eigen::VectorXd lam(m);
    for (int i = 0; i < m; ++i) lam(i) = pos(rng);
    q.f = -q.H * zstar - q.G.transpose() * lam;
    auto s = index::DenseQpSolver::create(q.H, q.G);
    ASSERT_TRUE(s.ok());
    ASSERT_EQ(s.value().solve(q.f, q.b), index::QpOutcome::kOptimal) << "trial " << t;
    EXPECT_LE((s.value().z() - zstar).cwiseAbs().maxCoeff(), 1e-8) << "trial " << t;
    expect_kkt(q, s.value(), "trial " + std::to_string(t));
    EXPECT_LE(static_cast<int>(s.value().active_set().size()), n);
  }
}

TEST(DenseQpSolver, WeaklyActiveConstraints) {
  // The unconstrained minimiser lies exactly on some constraints: they are
  // active with zero multiplier.
  std::mt19937_64 rng(10);
  for (int t = 0; t < 200; ++t) {
    RandomQp q;
    const int n = 5, m = 12;
    q.H = random_spd(rng, n);
    q.G = random_matrix(rng, m, n);
    const Eigen::VectorXd zstar = random_matrix(rng, n, 1);
    q.f = -q.H * zstar;
    q.b = q.G * zstar;
    std::uniform_real_distribution<double> u(0, 1);
    for (int i = 3; i < m; ++i) q.b(i) += u(rng);  // rows 0..2 weakly active
    auto s = index::DenseQpSolver::create(q.H, q.G);
    ASSERT_EQ(s.value().solve(q.f, q.b), index::QpOutcome::kOptimal);
    EXPECT_LE((s.value().z() - zstar).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LE(s.value().lambda().cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(DenseQpSolver, DetectsInfeasibility) {
  // Farkas: y >= 0 with G'y = 0 and b'y < 0 proves {G z <= b} empty.
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> pos(0.1, 1.0);
  for (int t = 0; t < 300; ++t) {
    const int n = 1 + t % 8, m = n + 2 + t % 5;
    RandomQp q;
    q.H = random_spd(rng, n);
    q.f = random_matrix(rng, n, 1);
    q.G = random_matrix(rng, m, n);
    Eigen::VectorXd y(m);
    for (int i = 0; i < m; ++i) y(i) = pos(rng);
    q.G.row(m - 1) = -(y.head(m - 1).transpose() * q.G.topRows(m - 1)) / y(m - 1);
    q.b = random_matrix(rng, m, 1);
    const double excess = y.dot(q.b);
    q.b(m - 1) -= (excess + pos(rng)) / y(m - 1);  // now b'y < 0
    ASSERT_LT(y.dot(q.b), 0);
    auto s = index::DenseQpSolver::create(q.H, q.G);
    EXPECT_EQ(s.value().solve(q.f, q.b), index::QpOutcome::kInfeasible) << "trial " << t;
  }
  // A zero row with a negative right-hand side.
  Eigen::MatrixXd H = Eigen::MatrixXd::Identity(2, 2), G = Eigen::MatrixXd::Zero(1, 2);
  auto s = index::DenseQpSolver::create(H, G);
  EXPECT_EQ(s.value().solve(Eigen::VectorXd::Zero(2), Eigen::VectorXd::Constant(1, -1.0)),
            index::QpOutcome::kInfeasible);
  EXPECT_EQ(s.value().solve(Eigen::VectorXd::Zero(2), Eigen::VectorXd::Constant(1, 1.0)),
            index::QpOutcome::kOptimal);
}

TEST(DenseQpSolver, NearlyParallelInfeasibleRowsEndQuickly) {
  // {a x <= c} and {(a + eps r) x >= c + gap} within a box: empty, since
  // eps |r|_1 |x|_inf < gap. The second row is nearly dependent on the first
  // (a pivot under singular_tol); the solver once left it out, found it
  // again at once and looped to max_iterations (kIterationLimit on a
  // problem with a proof of emptiness at hand).
  std::mt19937_64 rng(31);
  constexpr int kN = 6;
  int infeasible = 0;
  for (int t = 0; t < 200; ++t) {
    const Eigen::VectorXd a = random_matrix(rng, kN, 1).normalized();
    const Eigen::VectorXd r = random_matrix(rng, kN, 1).normalized();
    Eigen::MatrixXd G(2 * kN + 2, kN);
    Eigen::VectorXd b(2 * kN + 2);
    G.topRows(kN).setIdentity();
    G.middleRows(kN, kN) = -Eigen::MatrixXd::Identity(kN, kN);
    b.head(2 * kN).setConstant(1.5);
    G.row(2 * kN) = a.transpose();
    b(2 * kN) = 0.1 * (t % 5);
    G.row(2 * kN + 1) = -(a + 1e-6 * r).transpose();
    b(2 * kN + 1) = -(b(2 * kN) + 1e-3);
    index::QpOptions options;
    options.precompute_gram = false;
    auto s = index::DenseQpSolver::create(Eigen::MatrixXd::Identity(kN, kN), G, options);
    const Eigen::VectorXd to = 2 * random_matrix(rng, kN, 1);
    const index::QpOutcome outcome = s.value().solve(-to, b);
    EXPECT_NE(outcome, index::QpOutcome::kOptimal) << "trial " << t << ": the set is empty";
    EXPECT_LT(s.value().iterations(), 60)
        << "trial " << t << " ended " << index::to_string(outcome);
    infeasible += outcome == index::QpOutcome::kInfeasible ? 1 : 0;
  }
  RecordProperty("infeasible_proofs", infeasible);
}

TEST(DenseQpSolver, WarmStartFromTheOptimalSetConvergesAtOnce) {
  std::mt19937_64 rng(14);
  for (int t = 0; t < 200; ++t) {
    const RandomQp q = random_feasible_qp(rng, 9, 60);
    auto s = index::DenseQpSolver::create(q.H, q.G);
    ASSERT_EQ(s.value().solve(q.f, q.b), index::QpOutcome::kOptimal);
    const Eigen::VectorXd z = s.value().z();
    const std::vector<int> active = s.value().active_set();
    ASSERT_EQ(s.value().solve(q.f, q.b, active), index::QpOutcome::kOptimal);
    EXPECT_LE((s.value().z() - z).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_EQ(s.value().iterations(), 0);
    // A bad warm start (random rows, out-of-range ids) still ends optimal.
    const std::vector<int> junk = {0, 5, 17, 59, 77, -3, 5};
    ASSERT_EQ(s.value().solve(q.f, q.b, junk), index::QpOutcome::kOptimal);
    EXPECT_LE((s.value().z() - z).cwiseAbs().maxCoeff(), 1e-8);
  }
}

TEST(DenseQpSolver, CreateRefusesBadInput) {
  Eigen::MatrixXd H(2, 2);
  H << 1, 2, 2, 1;  // indefinite
  EXPECT_FALSE(index::DenseQpSolver::create(H, Eigen::MatrixXd::Zero(1, 2)).ok());
  EXPECT_FALSE(
      index::DenseQpSolver::create(Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Zero(1, 3))
          .ok());
  Eigen::MatrixXd N = Eigen::MatrixXd::Identity(2, 2);
  N(0, 1) = NAN;
  EXPECT_FALSE(index::DenseQpSolver::create(N, Eigen::MatrixXd::Zero(1, 2)).ok());
  index::QpOptions bad;
  bad.max_iterations = 0;
  EXPECT_FALSE(bad.is_valid().ok());
  EXPECT_FALSE(index::DenseQpSolver::create(Eigen::MatrixXd::Identity(2, 2),
                                            Eigen::MatrixXd::Zero(1, 2), bad)
                   .ok());
}

TEST(DenseQpSolver, IterationLimitIsAnOutcome) {
  std::mt19937_64 rng(15);
  index::QpOptions opt;
  opt.max_iterations = 1;
  int limited = 0;
  for (int t = 0; t < 50; ++t) {
    const RandomQp q = random_feasible_qp(rng, 9, 60);
    auto full = index::DenseQpSolver::create(q.H, q.G);
    ASSERT_EQ(full.value().solve(q.f, q.b), index::QpOutcome::kOptimal);
    if (full.value().iterations() <= 1) continue;
    auto s = index::DenseQpSolver::create(q.H, q.G, opt);
    EXPECT_EQ(s.value().solve(q.f, q.b), index::QpOutcome::kIterationLimit);
    ++limited;
  }
  EXPECT_GT(limited, 10);
}

}  // namespace
}  // namespace flatmpc
