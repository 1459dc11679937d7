// The certified small LP behind the adversarial states (box_feasibility)
// against GLPK's simplex, and the adversarial states themselves: every
// region's centre lies inside it (strictly, by its radius), the sequential
// search finds that region or one holding the centre within the tolerance,
// and the facet points lie inside their region.
#include <gtest/gtest.h>

#include <random>

#include "box_feasibility.hpp"
#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/region_points.hpp"
#include "flatmpc/partition/lp.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

constexpr double kLpTol = 1e-9;

// min t s.t. A x - t <= c, lo <= x <= hi, by GLPK: rows [A -1; I 0; -I 0].
double glpk_least_worst_violation(const Eigen::MatrixXd& A, const Eigen::VectorXd& c,
                                  const index::StateVector& lo, const index::StateVector& hi) {
  const Eigen::Index m = A.rows();
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(m + 12, 7);
  Eigen::VectorXd g(m + 12);
  G.topLeftCorner(m, 6) = A;
  G.col(6).head(m).setConstant(-1.0);
  g.head(m) = c;
  G.block(m, 0, 6, 6).setIdentity();
  g.segment(m, 6) = hi;
  G.block(m + 6, 0, 6, 6) = -Eigen::MatrixXd::Identity(6, 6);
  g.tail(6) = -lo;
  auto lp = partition::LpSolver::create(G);
  Eigen::VectorXd cost = Eigen::VectorXd::Zero(7);
  cost(6) = 1.0;
  EXPECT_EQ(lp.value().minimize_by_simplex(cost, g), partition::LpOutcome::kOptimal);
  return lp.value().value();
}

TEST(BoxFeasibility, AgreesWithTheSimplexAndProvesWhatItClaims) {
  std::mt19937_64 rng(26);
  std::normal_distribution<double> nd(0, 1);
  const index::StateVector lo = index::StateVector::Constant(-1.5),
                           hi = index::StateVector::Constant(1.5);
  int met = 0, missed = 0;
  for (int t = 0; t < 400; ++t) {
    const int m = 3 + t % 30;
    Eigen::MatrixXd A(m, 6);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < 6; ++j) A(i, j) = nd(rng);
    A.rowwise().normalize();
    // Offsets around a random point: some sets empty, some thin, some wide.
    index::StateVector p;
    for (int j = 0; j < 6; ++j) p(j) = 1.2 * (2 * (nd(rng) > 0) - 1) * std::abs(nd(rng)) / 3;
    Eigen::VectorXd c = A * p;
    for (int i = 0; i < m; ++i) c(i) += 0.3 * nd(rng) - (t % 3 == 0 ? 0.2 : 0.0);
    if (t % 7 == 0) {  // a nearly parallel pair, as a rounded cut and a facet
      A.row(m - 1) = -(A.row(0) + 1e-6 * A.row(1)).normalized();
      c(m - 1) = -c(0) + (t % 2 ? 1e-4 : -1e-4);
    }
    const index::internal::BoxFeasibility f =
        index::internal::box_feasibility(A, c, lo, hi, index::StateVector::Zero());
    ASSERT_NE(f.outcome, index::QpOutcome::kIterationLimit) << "trial " << t;
    const double oracle = glpk_least_worst_violation(A, c, lo, hi);
    EXPECT_NEAR(f.worst, oracle, kLpTol * (1 + std::abs(oracle))) << "trial " << t;
    if (f.outcome == index::QpOutcome::kOptimal) {
      ++met;
      EXPECT_LE((A * f.point - c).maxCoeff(), 1e-12 + 1e-12) << "trial " << t;
      EXPECT_TRUE((f.point.array() >= lo.array()).all() && (f.point.array() <= hi.array()).all());
    } else {
      ++missed;
      EXPECT_GT(oracle, 0.0) << "trial " << t << ": a proof of emptiness for a set that meets";
    }
  }
  EXPECT_GT(met, 50);
  EXPECT_GT(missed, 50);
}

TEST(RegionPoints, EveryCentreAndFacetPointLiesInItsRegion) {
  auto loaded = index::ExplicitMpc::load(testing::store_with_horizon(2));
  ASSERT_TRUE(loaded) << loaded.error().message;
  const index::ExplicitMpc& mpc = loaded.value();
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  ASSERT_EQ(static_cast<int>(centres.size()), mpc.num_regions());
  for (int id = 0; id < mpc.num_regions(); ++id) {
    const index::InteriorPoint& c = centres[static_cast<std::size_t>(id)];
    const index::Region r = mpc.region(id);
    ASSERT_GT(c.radius, 0.0) << "region " << id << ": full-dimensional regions have a ball";
    EXPECT_LE(r.violation(c.x), -c.radius + 1e-12) << "region " << id;
    const int found = mpc.locate_first_hit(c.x);
    ASSERT_GE(found, 0) << "region " << id;
    EXPECT_LE(mpc.region(found).violation(c.x), index::kBoundaryTolerance) << "region " << id;
    for (const index::StateVector& x : index::facet_points(mpc, id, c.x)) {
      EXPECT_LE(r.violation(x), 0.0) << "region " << id << ": a facet point outside";
      // inset (1e-3) of the way from the centre is left to the facet.
      const double way = (x - c.x).norm() / (1 - 1e-3);
      EXPECT_GE(r.violation(x), -1e-3 * way - 1e-12) << "region " << id << ": far inside";
    }
  }
}

}  // namespace
}  // namespace flatmpc
