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

// The facets of a thin region of the sv_5_3 store (s1 = 5, s2 = 3; active
// set {10, 14, 37, 44, 49, 54}, Chebyshev radius 2.6e-5) and its centre.
// Maximising x4 over them, the proximal method fails twice and GLPK's dual
// simplex ends "optimal" at x4 = 0 while the region reaches x4 = 0.1955 (and
// its centre lies at 0.0209): its bounding box left out most of the region,
// and the coverage certificate found 11 holes beside it (issue 27). GLPK's
// answer now carries the gap its multipliers prove.
TEST(LpSolver, GlpksShortVertexGetsTheGapItsMultipliersProve) {
  Eigen::MatrixXd A(14, 6);
  A << -7.5038925474166016e-13, 8.9599295435983958e-13, 0.99503719021011261,
      -1.6191562560153987e-13, 2.7111840031517439e-13, 0.099503719019763653,
      -5.9974177640583802e-13, -0.1282402171998922, 0.98673879856510816, -1.2446793565645506e-13,
      -0.012824021719916543, 0.098673879855504631, 2.1572773728193639e-13, 0.043229348854196471,
      -0.99409769806514814, 6.6986325433740804e-14, 0.0043229348854143335, -0.099409769807560194,
      -4.965541402854521e-12, -0.99503719021006731, 1.5429391264239663e-10, 1.2614700547181592e-13,
      -0.099503719020217221, 1.2717715385343266e-11, 0.014419900704435443, -0.014419900704404978,
      0.99482212007173365, 0.0028839801408870915, -0.0028839801408853507, 0.09948089093099545,
      -0.014420281632569197, 0.014420281632538732, -0.99482197790173665, -0.0028840563265138466,
      0.0028840563265121041, -0.099482197790173685, 0.012966954015125529, -0.073331285927610027,
      0.99225276286872832, 0.0025911368005888296, -0.0060386871935991385, 0.099225276286872888,
      -0.043188609587252555, 0.04318860958722226, -0.99316086204845722, -0.0043188609586816973,
      0.004318860958679816, -0.099316086204839824, 0.014420082221477051, -0.013528410016047697,
      0.99483464284646428, 0.0028840164442954122, -0.0028394328340237275, 0.099482143191838859,
      0.014347348451030636, -0.014347348451003031, 0.99484916100493592, 0.0028694696902061274,
      -0.0028694696902049773, 0.099231982344501188, 3.5482810960652126e-14, 0.99875233887784509,
      -1.3625399408890417e-12, 5.3224216440978191e-15, 0.049937616943883698, -1.135449950740868e-13,
      0.021609513545557561, -0.043219027091519861, 0.99386033987556899, 0.0032414270318121999,
      -0.0043219027091098844, 0.099386033987556896, 0, 1, 0, 0, 0, 0, 0, 0, -1, 0, 0, 0;
  Eigen::VectorXd b(14), centre(6), lo(6), hi(6);
  b << -1.5142515937161982, -1.6939833938046609, 1.5779327918442134, -1.4925557845532684,
      -1.5575761452821233, 1.5576300812984529, -1.6397280033256125, 1.6412286649618286,
      -1.5562584100270924, -1.5572870013678899, 1.4981285083149083, -1.609970303120912, 1.5, 1.5;
  centre << -1.4788298117699197, 1.4979330297246281, -1.4999736433461646, -0.15739510723335326,
      0.020934573917549437, -0.2207119171522714;
  lo << -1.5, -1.5, -1.5, -1, -1, -1;
  hi = -lo;
  ASSERT_LE((A * centre - b).maxCoeff(), 0.0);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(6);
  c(4) = -1.0;  // maximise x4
  auto lp = partition::LpSolver::create(A);
  ASSERT_TRUE(lp.ok());
  lp.value().set_enclosure(lo, hi);
  for (const bool simplex_only : {false, true}) {
    SCOPED_TRACE(simplex_only ? "GLPK alone" : "proximal, then GLPK");
    const partition::LpOutcome o =
        simplex_only ? lp.value().minimize_by_simplex(c, b) : lp.value().minimize(c, b, centre);
    ASSERT_EQ(o, partition::LpOutcome::kOptimal);
    const double bound = lp.value().value() - lp.value().gap();
    // A lower bound of the minimum: below every feasible point's value.
    EXPECT_LE(bound, c.dot(centre));
    EXPECT_LE(bound, -0.1954) << "value " << lp.value().value() << " gap " << lp.value().gap();
  }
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
