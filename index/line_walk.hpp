// Internal to the index library: the walk along a segment. From a point g
// that a region holds, the walk follows the segment from g to x and crosses
// the regions it meets in the order it meets them, until the one holding x.
//
// Why a second walk: the facet walk (facet_walk.hpp) steps across the most
// violated facet, which is fast but has no progress measure, so where the
// regions are thin and a facet has several regions beyond it, it loops or
// reaches a dead end (1,008 of the paper store's 20,125 region centres, 5 %,
// then paid an R-tree query of 8.7 us at the median). Along a segment every
// step moves forward (the crossing's parameter grows strictly), so the walk
// cannot loop, and a convex region meets a segment in one piece, so it is
// crossed once: the steps are at most the regions the segment meets.
//
// Each crossing needs the region beyond the exit point p (just past where
// the segment leaves the region). The partition's table names one region
// per facet (the builder's move rule); where that one does not hold p, the
// candidates are the regions that carry the crossed row's hyperplane
// reversed (indexed once, by the row rounded to 1e-6), then those that
// carry another row tight at the crossing, each tested only when its box
// holds p. A candidate is taken when it holds p and the segment leaves it
// beyond the crossing. Where none is, the walk gives up (-1) and the
// caller's cold locator answers, so an answer is always the exact test's.
//
// Thread-safety: immutable after construction; walk() is const.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "flatmpc/index/locator.hpp"

namespace flatmpc::index::internal {

class LineWalk {
 public:
  explicit LineWalk(const ExplicitMpc& mpc);

  // The region holding x (violation <= kBoundaryTolerance), reached along
  // the segment from `from`, which region `start` must hold; -1 when it
  // does not, when the segment leaves the partition, when no candidate
  // holds a crossing's exit point, or after kMaxSteps crossings.
  // stats (optional): candidates += regions tested, walk_steps += crossings.
  // boundary (optional): set when the walk gave up at a row with no region
  // beyond it, neither named by the table nor carrying the row reversed
  // (where the segment leaves the partition: x is most likely outside the
  // feasible set), cleared otherwise.
  int walk(const StateVector& from, int start, const StateVector& x, LocateStats* stats = nullptr,
           bool* boundary = nullptr) const;

  // The same from region start's interior point (its Chebyshev centre); -1
  // also where it has none (has_centre).
  int walk_from(int start, const StateVector& x, LocateStats* stats = nullptr,
                bool* boundary = nullptr) const;
  bool has_centre(int region) const {
    return region >= 0 && region < static_cast<int>(centres_.size()) &&
           !std::isnan(centres_[region](0));
  }

  // Region's interior point. Precondition: has_centre(region).
  const StateVector& centre(int region) const { return centres_[region]; }
  // Every region's interior point, NaN where it has none.
  const std::vector<StateVector>& centres() const { return centres_; }

  std::size_t memory_bytes() const;

  static constexpr int kMaxSteps = 64;

 private:
  // One pass over region r's rows for the segment from + s' (x - from):
  // its worst row at x and at s' = s, and where (least s' over the rows x
  // lies further out on) and by which row the segment leaves it (INFINITY
  // and -1: it does not).
  struct Pass {
    double at_x = -INFINITY, at_s = -INFINITY, exit = INFINITY;
    int row = -1;
  };
  Pass pass(int r, const StateVector& from, const StateVector& x, double s) const;
  // The region beyond row `row` of r at the exit point (s just past t),
  // with its pass in *next, or -1.
  int cross(int r, int row, const StateVector& from, const StateVector& x, double t, double s,
            Pass* next, LocateStats* stats) const;

  // Whether region r's bounding box holds p (within kPush): the cheap
  // filter before a candidate's rows are read.
  bool box_holds(int r, const StateVector& p) const;

  const ExplicitMpc& mpc_;
  // Bounding boxes in single precision, rounded outwards: a candidate's
  // filter reads 48 contiguous bytes, not the region's view.
  struct Box {
    float lo[kStateDim], hi[kStateDim];
  };
  std::vector<Box> boxes_;
  // Per region its Chebyshev centre (region_points.hpp), NaN where the LP
  // found no ball.
  std::vector<StateVector> centres_;
  std::vector<std::int32_t> row_first_;  // region -> its first row; size regions + 1
  // Per row: the group of rows that carry its hyperplane reversed, or -1;
  // group g's regions are members_[group_first_[g] .. group_first_[g + 1]).
  std::vector<std::int32_t> reversed_group_;
  std::vector<std::int32_t> group_first_, members_;
};

}  // namespace flatmpc::index::internal
