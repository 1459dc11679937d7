// The builder's LP solver (proximal point on the dual active-set QP solver)
// against GLPK's simplex as the oracle: random bounded LPs, an LP whose
// optimum lies at the end of a long edge the cost is nearly normal to (where
// the proximal steps used to crawl and run out), a solve that cannot finish
// in its step budget (it must not be taken as optimal), a sliver's LP whose
// certified bound must hold where the estimated one did not, and the Chebyshev
// ball of a slab thinner than the regions the builder keeps.
#include "flatmpc/partition/lp.hpp"

#include <gtest/gtest.h>

#include <random>

namespace flatmpc {
namespace {

constexpr double kValueTol = 1e-8;  // |proximal - simplex| beyond the reported gap bound

// The box |y_i| <= half plus random unit rows through a ball around 0.
void random_lp(std::mt19937_64& rng, int n, int extra, Eigen::MatrixXd* A, Eigen::VectorXd* b) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.2, 2.0);
  A->setZero(2 * n + extra, n);
  b->resize(2 * n + extra);
  for (int i = 0; i < n; ++i) {
    (*A)(2 * i, i) = 1.0;
    (*A)(2 * i + 1, i) = -1.0;
    (*b)(2 * i) = (*b)(2 * i + 1) = 3.0;
  }
  for (int k = 0; k < extra; ++k) {
    Eigen::VectorXd a(n);
    for (int i = 0; i < n; ++i) a(i) = g(rng);
    A->row(2 * n + k) = a.normalized().transpose();
    (*b)(2 * n + k) = u(rng);
  }
}

TEST(LpSolver, MatchesTheSimplexOnRandomBoundedLps) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 2 + trial % 6, extra = 4 + trial % 20;
    Eigen::MatrixXd A;
    Eigen::VectorXd b;
    random_lp(rng, n, extra, &A, &b);
    Eigen::VectorXd c(n);
    for (int i = 0; i < n; ++i) c(i) = g(rng);
    c.normalize();
    auto lp = partition::LpSolver::create(A);
    auto oracle = partition::LpSolver::create(A);
    ASSERT_TRUE(lp.ok() && oracle.ok());
    ASSERT_EQ(lp.value().minimize(c, b, Eigen::VectorXd::Zero(n)), partition::LpOutcome::kOptimal)
        << "trial " << trial;
    ASSERT_EQ(oracle.value().minimize_by_simplex(c, b), partition::LpOutcome::kOptimal);
    EXPECT_LE((A * lp.value().y() - b).maxCoeff(), 1e-9) << "trial " << trial;
    EXPECT_NEAR(lp.value().value(), oracle.value().value(), lp.value().gap() + kValueTol)
        << "trial " << trial << ": proximal " << lp.value().value() << ", simplex "
        << oracle.value().value() << ", gap bound " << lp.value().gap();
    EXPECT_GE(lp.value().value(), oracle.value().value() - kValueTol);
  }
}

// One of the builder's LPs (a box LP of a sliver region, rows 0 and 1 nearly
// opposite) on which the proximal answer stalled 0.058 from the optimum
// while its estimated gap was 1e-12: with an enclosure, value - gap is a
// proven lower bound, whatever the QP's round-off.
TEST(LpSolver, ACertifiedBoundHoldsOnASliverTheEstimateGotWrong) {
  Eigen::MatrixXd A(15, 6);
  A << 8.7647911729421354e-06, -0.99344690110505185, 0.025025150142646953, -0.050111315303130968,
      -0.099344690110505188, 0.0075156565730225902, 3.5052960756116466e-19, 0.99346865936745887,
      -0.025025698238154596, 0.049673432968372955, 0.099346865936745909, -0.0075158211793318885, 0,
      0.99313659911569763, -0.035215451556427461, 0.049656829955784881, 0.099313659911569763,
      -0.010514925691328525, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0,
      0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1, 0, -1, 0, 0, 0, 0, 0, 0, -1, 0, 0, 0,
      0, 0, 0, -1, 0, 0, 0, 0, 0, 0, -1, 0, 0, 0, 0, 0, 0, -1;
  Eigen::VectorXd b(15), c(6), y0(6);
  b << 1.4861302515307964, -1.4866120551927278, -1.5014983148164371, 1, 1.5, 1.5, 1.5, 1.5, 1, 1,
      1.5, 1.5, 1, 1, 1;
  c << -1, 0, 0, 0, 0, 0;
  y0 << -1.4999985640445352, -1.4933934796925803, 1.3881112880577671, 0.99999856404599263,
      -0.14933934797113518, 0.40878889172073801;
  auto oracle = partition::LpSolver::create(A);
  auto lp = partition::LpSolver::create(A);
  ASSERT_TRUE(lp.ok() && oracle.ok());
  ASSERT_EQ(oracle.value().minimize_by_simplex(c, b), partition::LpOutcome::kOptimal);
  lp.value().set_enclosure(Eigen::VectorXd::Constant(6, -1.5), Eigen::VectorXd::Constant(6, 1.5));
  ASSERT_EQ(lp.value().minimize(c, b, y0), partition::LpOutcome::kOptimal);
  EXPECT_LE(lp.value().value() - lp.value().gap(), oracle.value().value() + 1e-9)
      << "proximal " << lp.value().value() << " gap " << lp.value().gap() << ", simplex "
      << oracle.value().value();
  EXPECT_LE(lp.value().gap(), partition::LpOptions{}.certified_gap_tol);
}

// min c'y over {0 <= y2 <= 1, |y1| <= 50} with c = (-1e-5, 1): the optimum
// (50, 0) is at the end of an edge along which the cost falls by 1e-5 a
// unit; proximal steps of weight 1e-4 cover 0.1 a step there.
Eigen::MatrixXd long_edge_rows() {
  Eigen::MatrixXd A(4, 2);
  A << 1, 0, -1, 0, 0, 1, 0, -1;
  return A;
}

TEST(LpSolver, EndsALongFlatEdgeInAFewSteps) {
  Eigen::VectorXd b(4), c(2);
  b << 50, 50, 1, 0;
  c << -1e-5, 1.0;
  auto lp = partition::LpSolver::create(long_edge_rows());
  ASSERT_TRUE(lp.ok());
  ASSERT_EQ(lp.value().minimize(c, b, Eigen::Vector2d(0.0, 0.5)), partition::LpOutcome::kOptimal);
  EXPECT_NEAR(lp.value().y()(0), 50.0, 1e-7);
  EXPECT_NEAR(lp.value().y()(1), 0.0, 1e-9);
  EXPECT_EQ(lp.value().fallbacks(), 0);
  EXPECT_LT(lp.value().qp_solves(), 20) << "the proximal steps crawled along the edge";
}

TEST(LpSolver, AnUnfinishedSolveIsNotTakenAsOptimal) {
  Eigen::VectorXd b(4), c(2);
  b << 50, 50, 1, 0;
  c << -1e-5, 1.0;
  partition::LpOptions o;
  o.max_outer = 1;  // one proximal step cannot reach (50, 0)
  auto lp = partition::LpSolver::create(long_edge_rows(), o);
  ASSERT_TRUE(lp.ok());
  ASSERT_EQ(lp.value().minimize(c, b, Eigen::Vector2d(0.0, 0.5)), partition::LpOutcome::kOptimal);
  // The answer came from the simplex, not from the unfinished proximal point.
  EXPECT_EQ(lp.value().fallbacks(), 1);
  EXPECT_NEAR(lp.value().y()(0), 50.0, 1e-7);
  EXPECT_EQ(lp.value().gap(), 0.0);
}

TEST(ChebyshevBall, ThinSlabHasItsRadius) {
  // |y1 + y2 + ... + y6| / sqrt(6) <= 1e-7 inside the box |y_i| <= 1.
  const int n = 6;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2 * n + 2, n);
  Eigen::VectorXd b = Eigen::VectorXd::Ones(2 * n + 2);
  for (int i = 0; i < n; ++i) {
    A(2 * i, i) = 1.0;
    A(2 * i + 1, i) = -1.0;
  }
  const Eigen::RowVectorXd slab = Eigen::RowVectorXd::Ones(n) / std::sqrt(double(n));
  A.row(2 * n) = slab;
  A.row(2 * n + 1) = -slab;
  b(2 * n) = b(2 * n + 1) = 1e-7;
  const Eigen::VectorXd hint = Eigen::VectorXd::Constant(n, 0.5);  // outside the slab
  const partition::ChebyshevBall ball = partition::chebyshev_ball(A, b, hint, 1e3);
  ASSERT_TRUE(ball.ok);
  EXPECT_NEAR(ball.radius, 1e-7, 1e-9);
  EXPECT_LE((A * ball.center - b).maxCoeff(), -ball.radius + 1e-12);
}

}  // namespace
}  // namespace flatmpc
