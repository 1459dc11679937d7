// The facet walk's single-precision test (index/facet_walk.hpp) against the
// double-precision one, on the paper's setup with Np = 2 (1,523 regions):
// a region is called inside exactly where its rows say so in double
// precision, at states placed on either side of every facet by less than
// and more than the float rounding bound (kFloatSlack), where a bound too
// tight would let float's rounding decide wrongly; and at states far from
// the origin, where the bound grows with |x|_1. probe_holds, which stops at
// the first row x lies surely beyond, decides alike.
#include "facet_walk.hpp"

#include <gtest/gtest.h>

#include <memory>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/region_points.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

TEST(FacetWalk, SinglePrecisionDecidesAsDoublePrecisionOnEitherSideOfEveryFacet) {
  const index::ExplicitMpc mpc = index::ExplicitMpc::load(testing::store_with_horizon(2)).value();
  const std::unique_ptr<index::Locator> cold = index::make_locator("rtree", mpc);
  const index::internal::FacetWalk walk(mpc, *cold);
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  // Offsets along a facet's normal, in and out: below, near and beyond the
  // bound's size at these states (about 1.2e-6 (1 + |x|_1 + max|h|)).
  const double offsets[] = {1e-9, 1e-8, 1e-7, 3e-7, 1e-6, 3e-6, 1e-5, 1e-4};
  long long tested = 0, inside = 0, outside = 0, stopped = 0;
  for (int r = 0; r < mpc.num_regions(); ++r) {
    if (centres[r].radius <= 0.0) continue;
    const index::Region region = mpc.region(r);
    for (Eigen::Index i = 0; i < region.H.rows(); ++i) {
      // The centre's projection on row i's hyperplane: on the facet's
      // plane, inside the other rows where the region is wide there.
      const index::StateVector c = centres[r].x;
      const double gap = region.h(i) - region.H.row(i).dot(c);
      const index::StateVector on = c + gap * region.H.row(i).transpose();
      for (const double scale : {1.0, 1e3}) {
        for (const double off : offsets) {
          for (const double side : {-1.0, 1.0}) {
            const index::StateVector x = scale * on + side * off * region.H.row(i).transpose();
            const bool exact = region.violation(x) < 0.0;
            const index::internal::FacetWalk::Query q = walk.query(x);
            const index::internal::FacetWalk::Probe p = walk.probe(q, r);
            ASSERT_EQ(p.inside, exact)
                << "region " << r << " row " << i << " offset " << side * off << " scale " << scale;
            // The test that stops at the first row x lies surely beyond
            // decides alike, and stops only where x is outside.
            const index::internal::FacetWalk::Probe held = walk.probe_holds(q, r);
            ASSERT_EQ(held.inside, exact) << "region " << r << " row " << i;
            ASSERT_TRUE(held.complete || !exact) << "region " << r << " row " << i;
            stopped += held.complete ? 0 : 1;
            ++tested;
            (exact ? inside : outside) += 1;
          }
        }
      }
    }
  }
  // Both answers are exercised, many of them within the bound.
  EXPECT_GT(tested, 100000);
  EXPECT_GT(inside, tested / 20);
  EXPECT_GT(outside, tested / 4);
  EXPECT_GT(stopped, outside / 4);
}

}  // namespace
}  // namespace flatmpc
