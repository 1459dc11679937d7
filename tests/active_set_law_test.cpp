// The library's laws against an oracle in extended precision: at the
// Chebyshev centre of every region, the plan from the region's active set by
// the whole KKT system of the condensed mpQP (H, F, G, w, S as condensed,
// nothing of the library's least-distance form), solved by full-pivot LU in
// long double. The library derives the law through M = G R^{-1} and the Gram
// matrix M_A M_A', which in the paper's 9-row regions lost up to 6e-7 at
// these points (issue 28, item 4); the C export, solving at run time with
// refinement, was within 1e-13.
#include <gtest/gtest.h>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/region_points.hpp"
#include "kkt_oracle.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

// As coverage_test.cpp: the paper's store in the Release suite, Np = 2
// under AddressSanitizer (where building the paper's takes minutes).
#if defined(__SANITIZE_ADDRESS__)
constexpr int kHorizon = 2;
#else
constexpr int kHorizon = 3;
#endif

TEST(ActiveSetLaw, FirstMoveAndPlanAreExactAtEveryRegionsCentre) {
  const auto loaded = index::ExplicitMpc::load(testing::store_with_horizon(kHorizon));
  ASSERT_TRUE(loaded.ok());
  const index::ExplicitMpc& mpc = loaded.value();
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  double worst_move = 0.0, worst_plan = 0.0;
  int worst_region = -1;
  for (int id = 0; id < mpc.num_regions(); ++id) {
    const index::StateVector& c = centres[static_cast<std::size_t>(id)].x;
    const auto exact = testing::exact_plan(mpc.mpqp(), mpc.region(id).active, c);
    index::Control got;
    mpc.control_in(id, c, 0.0, &got);
    Eigen::VectorXd plan;
    mpc.plan_in(id, c, &plan);
    ASSERT_EQ(plan.size(), exact.size());
    double move = 0.0;
    for (int i = 0; i < index::kInputDim; ++i)
      move = std::max(move, static_cast<double>(std::abs(got.v(i) - exact(i))));
    const double whole =
        static_cast<double>((plan.cast<long double>() - exact).cwiseAbs().maxCoeff());
    if (move > worst_move) worst_region = id;
    worst_move = std::max(worst_move, move);
    worst_plan = std::max(worst_plan, whole);
  }
  // 4.5e-10 on the paper's store: the double rounding of coefficients up to
  // 6e5 (before the extended-precision plan: 5.7e-7).
  EXPECT_LE(worst_move, 2e-9) << "region " << worst_region;
  EXPECT_LE(worst_plan, 2e-9);
}

// A multiplier lambda_j of A is -mu_j / s_j, with mu_j the slack of row j
// under A without j: one is constant in x exactly when the other is. Both
// sides of every region's active rows must say the same, else the
// lexicographic rule hands a region to a set that cuts it in two (issue 27).
void expect_multipliers_constant_as_slacks(const index::MpqpMaps& maps,
                                           const std::vector<int>& active) {
  const auto law = maps.law(active);
  ASSERT_TRUE(law.has_value());
  for (const int j : active) {
    std::vector<int> without;
    for (const int i : active) {
      if (i != j) without.push_back(i);
    }
    const auto other = maps.law(without);
    ASSERT_TRUE(other.has_value());
    EXPECT_EQ(law->constant[j], other->constant[j]) << "row " << j;
  }
}

TEST(ActiveSetLaw, AMultiplierIsConstantWhereTheSlackWithoutItIs) {
  const auto loaded = index::ExplicitMpc::load(testing::store_with_horizon(2));
  ASSERT_TRUE(loaded.ok());
  const index::ExplicitMpc& mpc = loaded.value();
  for (int id = 0; id < mpc.num_regions(); ++id) {
    const auto a = mpc.region(id).active;
    SCOPED_TRACE("region " + std::to_string(id));
    expect_multipliers_constant_as_slacks(mpc.maps(), std::vector<int>(a.begin(), a.end()));
  }
}

// The facet lambda_j = 0 of A is the facet mu_j = 0 of A without j: the two
// regions must place it alike, or the states between them are in no region.
// At Np = 5, where a multiplier's row sums terms up to 4e10 times its value,
// the double maps placed it up to 1.8e-7 apart (the last 4 holes of issue
// 27); ill-conditioned sets now form their rows in extended precision.
TEST(ActiveSetLaw, BothSidesOfAMultipliersFacetPlaceItAlike) {
  const auto loaded = index::ExplicitMpc::load(testing::store_with_horizon(kHorizon));
  ASSERT_TRUE(loaded.ok());
  const index::ExplicitMpc& mpc = loaded.value();
  const index::MpqpMaps& maps = mpc.maps();
  double worst = 0.0;
  int compared = 0;
  for (int id = 0; id < mpc.num_regions(); ++id) {
    const std::vector<int> active(mpc.region(id).active.begin(), mpc.region(id).active.end());
    const auto law = maps.law(active);
    ASSERT_TRUE(law.has_value());
    for (const int j : active) {
      if (law->constant[j]) continue;
      std::vector<int> without;
      for (const int i : active) {
        if (i != j) without.push_back(i);
      }
      const auto other = maps.law(without);
      ASSERT_TRUE(other.has_value());
      ASSERT_FALSE(other->constant[j]) << "region " << id << " row " << j;
      // Unit rows of opposite sides: a x <= b and -a x <= -b.
      const double gap = std::max((law->rows.row(j) + other->rows.row(j)).cwiseAbs().maxCoeff(),
                                  std::abs(law->rhs(j) + other->rhs(j)));
      worst = std::max(worst, gap);
      ++compared;
    }
  }
  EXPECT_GT(compared, 1000);
  // Paper's store: 2.2e-9 in double, 2.3e-11 now, over 125,126 facets.
  EXPECT_LE(worst, 1e-9) << "over " << compared << " facets";
}

// The Np = 4 case that left 11 facet points in no region: under
// {1, 3, 9, 11, 16, 17, 51, 63, 68, 76} the slack of state row 75 does not
// depend on x (a tie, which the lexicographic rule gives to the set with
// 75), while lambda_75 of that set, the same function over a Schur pivot of
// 1e-4, was taken for a facet.
TEST(ActiveSetLaw, TheNp4SetWhoseTieCutItsRegionInTwo) {
  index::Problem p = testing::paper_problem();
  p.mpc.Np = 4;
  auto maps = index::MpqpMaps::create(index::condense(p));
  ASSERT_TRUE(maps.ok()) << maps.error().message;
  const std::vector<int> active = {1, 3, 9, 11, 16, 17, 51, 63, 68, 75, 76};
  expect_multipliers_constant_as_slacks(maps.value(), active);
  const auto law = maps.value().law(active);
  ASSERT_TRUE(law.has_value());
  EXPECT_TRUE(law->constant[75]);
}

}  // namespace
}  // namespace flatmpc
