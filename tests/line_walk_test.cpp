// The walk along a segment (index/line_walk.hpp) on the paper's setup with
// Np = 2 (1,523 regions), against the sequential search: from every region's
// centre to other regions' centres and to points just inside their facets,
// an answer is a region holding the state exactly with the sequential
// search's law, and the walk gives up (leaving the answer to the cold
// locator) only rarely and never in a loop; it refuses a start that does
// not hold its point and a state outside the partition.
#include "line_walk.hpp"

#include <gtest/gtest.h>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/region_points.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

const index::ExplicitMpc& np2() {
  static const index::ExplicitMpc mpc =
      index::ExplicitMpc::load(testing::store_with_horizon(2)).value();
  return mpc;
}

// The walk's answer against the sequential search's: the same region, or
// one with the same plan at x (two regions hold x only on a shared facet).
void expect_answer(const index::ExplicitMpc& mpc, const index::StateVector& x, int got) {
  const index::Region r = mpc.region(got);
  ASSERT_LE(r.violation(x), 0.0) << "region " << got << " at x = " << x.transpose();
  const int expected = mpc.locate_first_hit(x);
  ASSERT_GE(expected, 0) << "x = " << x.transpose();
  if (expected == got) return;
  Eigen::VectorXd a, b;
  mpc.plan_in(expected, x, &a);
  mpc.plan_in(got, x, &b);
  ASSERT_LE((a - b).cwiseAbs().maxCoeff(), 1e-8) << "x = " << x.transpose();
}

TEST(LineWalk, AnswersWithTheRegionHoldingTheStateFromEveryRegion) {
  const index::ExplicitMpc& mpc = np2();
  const index::internal::LineWalk walk(mpc);
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  const int n = mpc.num_regions();
  ASSERT_EQ(n, 1523);
  int tried = 0, answered = 0, most_steps = 0;
  for (int from = 0; from < n; ++from) {
    if (!walk.has_centre(from)) continue;
    // Three far targets (regions spread over the store) and the facet
    // points of one near target (the next region).
    std::vector<index::StateVector> targets;
    for (int k = 1; k <= 3; ++k) targets.push_back(centres[(from * 7919 + k * 509) % n].x);
    const int near = (from + 1) % n;
    for (const index::StateVector& p : index::facet_points(mpc, near, centres[near].x)) {
      targets.push_back(p);
    }
    for (const index::StateVector& x : targets) {
      if (mpc.locate_first_hit(x) < 0) continue;  // a centre without a ball
      index::LocateStats stats;
      const int got = walk.walk_from(from, x, &stats);
      ++tried;
      most_steps = std::max(most_steps, stats.walk_steps);
      ASSERT_LE(stats.walk_steps, index::internal::LineWalk::kMaxSteps);
      if (got < 0) continue;
      ++answered;
      expect_answer(mpc, x, got);
    }
  }
  // Measured: 24,209 of 24,279 answered (the rest where a crossing's exit
  // point lies in no candidate, at a face where rows meet), in at most 20
  // crossings.
  EXPECT_GT(tried, 20000);
  EXPECT_GE(answered, tried - tried / 200) << tried - answered << " gave up";
  EXPECT_LT(most_steps, index::internal::LineWalk::kMaxSteps);
}

TEST(LineWalk, RefusesAStartThatDoesNotHoldItsPointAndStatesOutsideThePartition) {
  const index::ExplicitMpc& mpc = np2();
  const index::internal::LineWalk walk(mpc);
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  const int a = 0, b = mpc.num_regions() / 2;
  ASSERT_NE(mpc.locate_first_hit(centres[b].x), a);
  EXPECT_EQ(walk.walk(centres[b].x, a, centres[a].x), -1);  // a does not hold b's centre
  EXPECT_EQ(walk.walk(centres[a].x, -1, centres[a].x), -1);
  EXPECT_EQ(walk.walk(centres[a].x, mpc.num_regions(), centres[a].x), -1);
  EXPECT_EQ(walk.walk_from(a, centres[a].x), a);  // no crossing at all
  // Beyond X (|q| <= 1.5): the segment leaves through a row with nothing
  // beyond it.
  index::StateVector far = centres[b].x;
  far(0) = 3.0;
  EXPECT_EQ(walk.walk_from(b, far), -1);
}

}  // namespace
}  // namespace flatmpc
