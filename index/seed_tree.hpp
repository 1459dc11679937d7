// Internal to the index library: a k-d tree over the regions' interior
// points, for the walks' start. seed(x) descends to a leaf and returns the
// region whose point, of the leaf's few, lies nearest x (in coordinates
// scaled to X's box): a region near x, from which the facet walk is short.
//
// Why: the grid's seeds lie in the big regions near its cells' centres, so
// a state in a small region near a corner of X walked about ten facets
// from there (per_region median, docs/locators.md), each step a cache miss
// or two. A region's own interior point is the best start there is; the
// leaf's nearest lies one or two facets from most states of its region.
//
// Why this layout: a descent is a chain of dependent loads, one cache miss
// a level once other work has evicted the tree. So three levels share one
// 64-byte block: a descent of 12 levels is four blocks and a leaf, about 5
// misses instead of 12. Coordinates are single precision, not quantized:
// near the corners of X dozens of centres lie within 1e-5 of each other,
// and with 16-bit coordinates (1.5e-5 of a side) 7 % of the regions'
// centres led to another region's, tied at the same quantized point.
//
// In front of the tree, a hash of fine cells (1/64 of X's side) holding
// their points: a state whose cell holds a point starts from the nearest
// of them after one bucket (one miss), not four blocks and a leaf.
//
// Only a start: the walk decides the answer, so an approximate nearest
// point (quantized, no backtracking across cells) costs steps, never a
// wrong answer. Thread-safety: immutable after construction; seed() const.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "flatmpc/index/locator.hpp"

namespace flatmpc::index::internal {

class SeedTree {
 public:
  // points[k] lies inside region ids[k]; lo and hi bound X (the scale).
  // tags (empty, or one per point): a word the caller keeps with each
  // point and gets back with it (the grid: where the region's rows are,
  // so that the walk's first test does not wait on a look-up of its own).
  SeedTree(const std::vector<StateVector>& points, const std::vector<int>& ids,
           const StateVector& lo, const StateVector& hi,
           const std::vector<std::uint32_t>& tags = {});

  // The region of the leaf's point nearest x, if that point lies within
  // max_distance of x (in X's sides, x clipped into X); else -1. Where no
  // point lies in x's cell of a coarse grid (kOccupancy cells a side), -1
  // at once, without a descent; also for a negative max_distance. With
  // max_distance >= kFineDiagonal, the nearest point of x's fine cell
  // where the hash holds that cell. tag (optional): that point's tag.
  int seed(const StateVector& x, float max_distance, std::uint32_t* tag = nullptr) const;

  int depth() const { return depth_; }
  // Points no leaf keeps (a leaf keeps kBucket).
  int dropped() const { return dropped_; }
  std::size_t memory_bytes() const;

  static constexpr int kBucket = 8;       // points a leaf holds at most
  static constexpr int kBlockLevels = 3;  // levels of cuts a block holds
  static constexpr std::size_t kFanout = std::size_t{1} << kBlockLevels;  // a block's children
  // The occupancy grid's cells a side: 8^6 bits, 32 KB. On the paper's
  // store 1,854 of its 262,144 cells hold a centre; 2.6 % of the states
  // with an active constraint lie in one (0.5 % of uniform states), so
  // most queries that miss the hub pay no descent.
  static constexpr int kOccupancyBits = 3;
  static constexpr int kOccupancy = 1 << kOccupancyBits;
  // In front of it, the same at 4^6 cells (512 bytes, so it stays in
  // cache where the 32 KB grid's word is a miss): on the paper's store 659
  // of its 4,096 cells hold a centre, and 66 % of the states with an active
  // constraint lie in none, so they learn that no start lies near without
  // the miss (a state in the thin layers about the hub asked the 32 KB grid
  // for about 400 cycles of its 1,100 with the caches flushed). Each coarse
  // cell is the union of 2^6 cells of the grid behind it, so the answer is
  // the same.
  static constexpr int kCoarseBits = 2;
  // The fine cells of the hash in front of the tree: 2^kFineBits a side
  // (1/64 of X's side), a cell's points (at most kPerCell; a fuller cell
  // is left to the tree) in one 64-byte bucket.
  static constexpr int kFineBits = 6;
  static constexpr int kPerCell = 3;
  // The longest distance (in X's sides) between two points of a fine cell:
  // a point found in x's cell lies at most this far from x.
  static constexpr float kFineDiagonal = 2.4495f / (1 << kFineBits);

 private:
  using Point = std::array<float, kStateDim>;  // scaled: X is [0, 1]^6
  // Nodes 1 .. 7 of a subtree of three levels, heap order (node j's
  // children are 2j and 2j + 1); block b's eight children are blocks
  // 8 b + 1 .. 8 b + 8.
  struct alignas(64) Block {
    float cut[8];
    std::uint8_t dim[8];
  };
  // A leaf's points and their regions (a leaf with fewer than kBucket
  // repeats its first).
  struct alignas(64) Leaf {
    Point p[kBucket];
    std::int32_t id[kBucket];
    std::uint32_t tag[kBucket];
  };
  // A fine cell of the hash: its key (a 32-bit mix of the cell's index,
  // never 0; 0: an empty bucket; two cells sharing a key cost a longer
  // walk, not a wrong answer), and per point its region (kNone: no more
  // points; kFull in the first slot: more than a bucket keeps, so the
  // tree decides), its tag and its place within the cell to 16 bits a side.
  static constexpr std::int32_t kNone = -1, kFull = -2;
  struct alignas(64) Bucket {
    Bucket() { std::fill(id, id + kPerCell, kNone); }  // whatever kPerCell is
    std::uint32_t key = 0;
    std::int32_t id[kPerCell];
    std::uint32_t tag[kPerCell] = {};
    std::uint16_t at[kPerCell][kStateDim] = {};
  };
  static_assert(sizeof(Block) == 64 && sizeof(Leaf) == 256 && sizeof(Bucket) == 64);

  Point scaled(const StateVector& x) const;
  // p's cell of the grid with 2^bits cells a side.
  template <int bits>
  static std::size_t occupancy_cell(const Point& p);
  // x's fine cell (its index) and x's place in it, to 16 bits a side.
  static std::uint64_t fine_cell(const Point& p, std::uint16_t at[kStateDim]);
  static std::uint32_t key_of(std::uint64_t cell);
  std::size_t bucket_of(std::uint32_t key) const;
  void fill_hash(const std::vector<Point>& pts, const std::vector<int>& ids,
                 const std::vector<std::uint32_t>& tags);
  // The region of the point in x's fine cell nearest x; -1 where the hash
  // does not decide (no such cell, or a cell with more than kPerCell).
  int hashed(std::uint32_t key, const std::uint16_t at[kStateDim], std::size_t first,
             std::uint32_t* tag) const;
  int descend(const Point& q, float max_distance, std::uint32_t* tag) const;
  // Cuts points order[begin, end) at tree level `level`, node j of block b.
  void split(const std::vector<Point>& pts, const std::vector<int>& ids,
             const std::vector<std::uint32_t>& tags, std::vector<int>& order, int begin, int end,
             int level, std::size_t b, int j, std::size_t leaf);

  int depth_ = 0, dropped_ = 0;
  StateVector lo_, per_side_;  // X's corner and 1 / side
  std::vector<Block> blocks_;
  std::vector<Leaf> leaves_;
  std::vector<std::uint64_t> occupied_;  // a bit per occupancy cell
  std::vector<Bucket> hash_;             // open addressing, linear probing
  // A bit per coarse cell.
  std::array<std::uint64_t, (std::size_t{1} << (kCoarseBits * kStateDim)) / 64> coarse_{};
};

}  // namespace flatmpc::index::internal
