// Internal to the index library: the walk across facets, on a table laid
// out for it. From a start region the walk steps across the most violated
// facet that has a region behind it until the state is inside.
//
// Why a table of its own: a walk step is bound by memory, not arithmetic. A
// Region keeps H, h and its neighbours in separate heap blocks, so a step
// waited on three or four dependent cache misses. Here a region's rows sit
// in one run of 128-byte blocks of four rows (coefficients and right-hand
// sides in single precision, with the region beyond each row), so a step
// costs one miss and a short stream. Single precision only steers the walk:
// a region is the answer when it holds the state by more than the rounding
// bound, or, within that bound, when the double-precision test
// (Region::violation) says so, so the answer is the one the double-precision
// walk gives.
//
// Thread-safety: immutable after construction; walk() is const.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "flatmpc/index/locator.hpp"

namespace flatmpc::index::internal {

// The point just beyond facet i of r: the facet's point nearest to toward,
// moved 1e-6 out along its normal (region_beyond_facet's point); none when
// the facet is empty.
std::optional<StateVector> point_beyond_facet(const Region& r, int i, const StateVector& toward);

class FacetWalk {
 public:
  // Where the builder's move rule named no region across a facet, the
  // region beyond it is found by the online QP's active set there, and by
  // point_query where that is degenerate; point_query is used during
  // construction only.
  FacetWalk(const ExplicitMpc& mpc, const Locator& point_query);

  // A state prepared for tests: x, its rounding bound, and x in float lanes.
  // The caller keeps x alive while the query is used.
  class Query {
   private:
    friend class FacetWalk;
    using Lanes = float __attribute__((vector_size(16)));  // four rows
    Query(const StateVector& x, float slack) : x(x), slack(slack) {}
    const StateVector& x;
    float slack;  // the rounding bound of a row's violation at x
    Lanes lanes[kStateDim];
  };
  Query query(const StateVector& x) const;

  // One region tested: whether it holds x exactly (as walk() decides), else
  // the most violated of its rows with a region behind it, how far x lies
  // beyond that row, and that region (row, next -1: none; also for a region
  // id out of range).
  struct Probe {
    bool inside = false;
    int row = -1;
    float violation = 0.0f;
    int next = -1;
    bool complete = true;  // false: stopped early, only inside (false) holds
  };
  Probe probe(const Query& q, int region) const;
  // The same, stopped at the first row that puts x beyond region by more
  // than the rounding bound (complete false, inside false): where the test
  // is only asked whether region holds x. The hub, which the grid asks
  // first, has dozens of rows, and a state near a corner of X lies beyond
  // one of the first few (per_region: about 120 cycles a query saved).
  Probe probe_holds(const Query& q, int region) const;

  // The region holding x exactly (max_i H_i x - h_i < 0), reached from
  // start; -1 when the walk leaves the partition, cannot go on, or takes
  // more than kMaxSteps steps (the caller falls back to a cold locator).
  // stats (optional): candidates += regions tested, walk_steps += steps.
  // ended (optional): the last region tested (-1: none), where a walk
  // that fails is as near x as it got.
  // start_rows (optional): rows_of(start), known beforehand, so that the
  // first test does not wait on the look-up of where start's rows are.
  int walk(const Query& q, int start, LocateStats* stats = nullptr, int* ended = nullptr,
           std::uint32_t start_rows = kNoRows) const;

  // Where region's rows are, in one word (first block and count), or
  // kNoRows where that does not fit (more than 2^24 blocks before it, or
  // more than 255 of its own) or region is out of range.
  std::uint32_t rows_of(int region) const;
  static constexpr std::uint32_t kNoRows = 0;

  std::size_t memory_bytes() const;

  static constexpr int kMaxSteps = 32;

  // A bound on |fl(H_i x - h_i) - (H_i x - h_i)| in single precision, relative
  // to 1 + |x|_1 + max|h|: a test whose float value lies beyond it decides
  // without the double-precision one. With u = 2^-24: rounding a, x and h
  // to float changes each product and h by at most 2u of its size (|a_d|
  // <= 1, the rows are unit), and the seven terms' sum (a product each and
  // six additions, in whatever order) adds at most 7u (1 + O(u)) of the
  // terms' magnitudes, |x|_1 + |h_i| at most: 9u = 5.4e-7 in all, and
  // 1.2e-6 leaves a margin of two. Why not a wider margin: with 1e-5, 24 %
  // of the paper store's region centres lay within the bound of their own
  // region's facets, and each paid the double-precision test's cache
  // misses (its view's offsets, then its rows); with 1.2e-6 the per_region
  // workload's locate takes 0.89 us at the median instead of 1.00 under a
  // flushed cache (p90 1.5 instead of 1.9).
  static constexpr double kFloatSlack = 1.2e-6;

 private:
  using Lanes = Query::Lanes;
  struct Block {
    Lanes a[kStateDim];    // H, column by column
    Lanes b;               // h
    std::int32_t next[4];  // the region beyond each row, or -1
  };
  static_assert(sizeof(Block) == 128);
  template <bool kStopBeyond = false>
  Probe test(const Query& q, int region) const {  // region in range
    return test<kStopBeyond>(q, region, first_[region], first_[region + 1]);
  }
  // The same, with region's blocks [begin, end) given.
  template <bool kStopBeyond = false>
  Probe test(const Query& q, int region, int begin, int end) const;

  const ExplicitMpc& mpc_;
  LoadArray<Block> blocks_;          // written in place once sized
  std::vector<std::int32_t> first_;  // region -> its first block; size regions + 1
  float h_bound_ = 0.0f;             // max |h_i| over all rows
};

}  // namespace flatmpc::index::internal
