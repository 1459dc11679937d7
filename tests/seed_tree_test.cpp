// The seed tree (index/seed_tree.hpp) against a brute-force search over its
// points: every point leads to its own region (but the few a leaf could not
// keep), an answer's point lies within the distance asked, and no answer
// comes where every point lies beyond it. Points are laid on a coarse
// lattice so that many share coordinates, as the regions' centres do near
// the corners of X (a tie at a cut once hid 7 % of them).
#include "seed_tree.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "splitmix64.hpp"

namespace flatmpc {
namespace {

using index::StateVector;
using index::internal::SeedTree;

struct Cloud {
  std::vector<StateVector> points;
  std::vector<int> ids;
  StateVector lo = StateVector::Constant(-2.0), hi = StateVector::Constant(3.0);
};

// n points in [lo, hi], each coordinate one of `steps` values (ties), the
// middles of `steps` equal slices (so that, steps a multiple of 8, none
// lies on a side of an occupancy cell).
Cloud lattice_cloud(int n, int steps, std::uint64_t seed) {
  Cloud c;
  index::internal::SplitMix64 random(seed);
  for (int k = 0; k < n; ++k) {
    StateVector x;
    for (int d = 0; d < index::kStateDim; ++d) {
      const double t = (std::floor(random.unit() * steps) + 0.5) / steps;
      x(d) = c.lo(d) + t * (c.hi(d) - c.lo(d));
    }
    c.points.push_back(x);
    c.ids.push_back(1000 + k);
  }
  return c;
}

// The distance in X's sides, as the tree measures it (x clipped into X).
double scaled_distance(const Cloud& c, const StateVector& x, const StateVector& p) {
  double s = 0.0;
  for (int d = 0; d < index::kStateDim; ++d) {
    const double side = c.hi(d) - c.lo(d);
    const double a = std::clamp((x(d) - c.lo(d)) / side, 0.0, 1.0);
    const double b = (p(d) - c.lo(d)) / side;
    s += (a - b) * (a - b);
  }
  return std::sqrt(s);
}

TEST(SeedTree, EveryPointLeadsToItsOwnRegionDespiteSharedCoordinates) {
  const Cloud c = lattice_cloud(5000, 12, 7);
  const SeedTree tree(c.points, c.ids, c.lo, c.hi);
  EXPECT_GE(tree.depth(), 9);  // 8 << 9 >= 5000
  int own = 0;
  for (std::size_t k = 0; k < c.points.size(); ++k) {
    const int got = tree.seed(c.points[k], 1e-6f);
    // A repeated point (the lattice repeats some) may name its twin.
    if (got >= 0 && c.points[got - 1000] == c.points[k]) ++own;
  }
  EXPECT_GE(own, static_cast<int>(c.points.size()) - tree.dropped());
  EXPECT_LE(tree.dropped(), static_cast<int>(c.points.size()) / 50);
}

TEST(SeedTree, AnswersLieWithinTheDistanceAskedAndStatesNearAPointAreAnswered) {
  const Cloud c = lattice_cloud(3000, 40, 11);
  const SeedTree tree(c.points, c.ids, c.lo, c.hi);
  index::internal::SplitMix64 random(5);
  int near = 0, near_answered = 0, far_answered = 0;
  for (int q = 0; q < 4000; ++q) {
    // Odd queries: a point moved by at most 1e-3 of X's sides; even ones:
    // anywhere in X or just outside it.
    StateVector x;
    const StateVector& p = c.points[q % c.points.size()];
    for (int d = 0; d < index::kStateDim; ++d) {
      const double side = c.hi(d) - c.lo(d);
      x(d) = q % 2 ? p(d) + (random.unit() - 0.5) * 2e-3 * side
                   : c.lo(d) - 0.1 * side + random.unit() * 1.2 * side;
    }
    const float limit = q % 4 < 2 ? 0.01f : 0.2f;
    const int got = tree.seed(x, limit);
    if (q % 2) ++near;
    if (got < 0) continue;
    (q % 2 ? near_answered : far_answered) += 1;
    ASSERT_GE(got, 1000);
    ASSERT_LT(got, 1000 + static_cast<int>(c.points.size()));
    EXPECT_LE(scaled_distance(c, x, c.points[got - 1000]), limit + 1e-5) << "query " << q;
  }
  // A state that near a point (and in its occupancy cell) has it, or a
  // nearer one, in its leaf, but where a cut runs between them.
  EXPECT_GE(near_answered, near * 9 / 10);
  // A state anywhere is answered only where a point lies in its cell of the
  // occupancy grid: in six dimensions, seldom.
  EXPECT_LT(far_answered, 200);
}

// A seed comes exactly where x's cell of the occupancy grid (8 a side)
// holds a point, whichever of the two grids in front of the tree (4 and 8
// cells a side) says no: counted here by brute force over the points.
TEST(SeedTree, ASeedComesExactlyWhereTheOccupancyCellHoldsAPoint) {
  const Cloud c = lattice_cloud(400, 16, 13);
  const SeedTree tree(c.points, c.ids, c.lo, c.hi);
  auto cell_of = [&](const StateVector& x) {
    long long cell = 0;
    for (int d = 0; d < index::kStateDim; ++d) {
      const double t = std::clamp((x(d) - c.lo(d)) / (c.hi(d) - c.lo(d)), 0.0, 1.0);
      cell = cell * SeedTree::kOccupancy +
             std::min(static_cast<int>(t * SeedTree::kOccupancy), SeedTree::kOccupancy - 1);
    }
    return cell;
  };
  std::vector<long long> held;
  for (const StateVector& p : c.points) held.push_back(cell_of(p));
  std::sort(held.begin(), held.end());
  index::internal::SplitMix64 random(17);
  int seeded = 0, empty = 0;
  for (int q = 0; q < 20000; ++q) {
    // A third of the states near a point (mostly in its occupancy cell), a
    // third beside one (mostly in its coarse cell only), a third anywhere.
    StateVector x;
    const StateVector& p = c.points[q % c.points.size()];
    const double spread = q % 3 == 0 ? 0.02 : 0.25;
    for (int d = 0; d < index::kStateDim; ++d) {
      const double side = c.hi(d) - c.lo(d);
      x(d) =
          q % 3 < 2 ? p(d) + (random.unit() - 0.5) * spread * side : c.lo(d) + random.unit() * side;
    }
    const bool holds = std::binary_search(held.begin(), held.end(), cell_of(x));
    const int got = tree.seed(x, 10.0f);
    ASSERT_EQ(got >= 0, holds) << "query " << q;
    (holds ? seeded : empty) += 1;
  }
  EXPECT_GT(seeded, 3000);
  EXPECT_GT(empty, 3000);
}

TEST(SeedTree, ThroughTheFineCellsEveryPointLeadsToItsOwnRegionWithItsTag) {
  // Within kFineDiagonal the hash answers first: each point's cell gives
  // the point itself (or a twin at the same place), and the tag kept with
  // it; where a cell holds more points than a bucket, the tree does.
  Cloud c = lattice_cloud(4000, 48, 13);
  std::vector<std::uint32_t> tags;
  for (int id : c.ids) tags.push_back(static_cast<std::uint32_t>(7 * id + 1));
  const SeedTree tree(c.points, c.ids, c.lo, c.hi, tags);
  int own = 0;
  for (std::size_t k = 0; k < c.points.size(); ++k) {
    std::uint32_t tag = 0;
    const int got = tree.seed(c.points[k], SeedTree::kFineDiagonal, &tag);
    ASSERT_GE(got, 1000);
    ASSERT_LT(got, 1000 + static_cast<int>(c.points.size()));
    EXPECT_EQ(tag, static_cast<std::uint32_t>(7 * got + 1));
    if (c.points[got - 1000] == c.points[k]) ++own;
  }
  EXPECT_GE(own, static_cast<int>(c.points.size()) - tree.dropped());
  // A state between two lattice points answers one within the diagonal,
  // whichever path found it.
  index::internal::SplitMix64 random(17);
  for (int q = 0; q < 2000; ++q) {
    StateVector x = c.points[q % c.points.size()];
    for (int d = 0; d < index::kStateDim; ++d) {
      x(d) += (random.unit() - 0.5) * 0.02 * (c.hi(d) - c.lo(d));
    }
    const int got = tree.seed(x, SeedTree::kFineDiagonal);
    if (got < 0) continue;
    EXPECT_LE(scaled_distance(c, x, c.points[got - 1000]), SeedTree::kFineDiagonal + 1e-5);
  }
}

TEST(SeedTree, AnEmptyTreeAndStatesFarOutsideGiveNoSeed) {
  const Cloud none;
  const SeedTree empty(none.points, none.ids, none.lo, none.hi);
  EXPECT_EQ(empty.seed(StateVector::Zero(), 10.0f), -1);
  Cloud c = lattice_cloud(200, 8, 3);
  c.points.push_back(c.lo);  // X's lowest corner
  c.ids.push_back(1200);
  const SeedTree tree(c.points, c.ids, c.lo, c.hi);
  EXPECT_EQ(tree.seed(StateVector::Constant(1e300), 1e-3f), -1);
  EXPECT_EQ(tree.seed(StateVector::Constant(-1e300), 1e-3f), 1200);  // clipped to X's corner
  EXPECT_EQ(tree.seed(c.lo, -1.0f), -1);  // nothing lies within a negative distance
}

}  // namespace
}  // namespace flatmpc
