#include "seed_tree.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "flatmpc/index/median_cut.hpp"

namespace flatmpc::index::internal {

SeedTree::SeedTree(const std::vector<StateVector>& points, const std::vector<int>& ids,
                   const StateVector& lo, const StateVector& hi,
                   const std::vector<std::uint32_t>& tags)
    : lo_(lo), per_side_((hi - lo).cwiseMax(1e-300).cwiseInverse()) {
  const int n = static_cast<int>(points.size());
  if (n == 0) return;
  std::vector<std::uint32_t> tag = tags;
  tag.resize(points.size(), 0);
  // Median cuts halve a cell's points, so with kBucket << depth >= n every
  // leaf holds at most kBucket, and (kBucket >= 2, the least such depth)
  // at least one.
  while ((static_cast<long long>(kBucket) << depth_) < n) ++depth_;
  std::size_t blocks = 0, per_level = 1;
  for (int level = 0; level < depth_; level += kBlockLevels, per_level *= kFanout) {
    blocks += per_level;
  }
  blocks_.assign(blocks, Block{});
  Leaf empty;  // a leaf no point reaches: points at infinity, no region
  for (int k = 0; k < kBucket; ++k) {
    empty.p[k].fill(std::numeric_limits<float>::infinity());
    empty.id[k] = -1;
    empty.tag[k] = 0;
  }
  leaves_.assign(std::size_t{1} << depth_, empty);
  std::vector<Point> pts(n);
  for (int k = 0; k < n; ++k) pts[k] = scaled(points[k]);
  occupied_.assign((std::size_t{1} << (kOccupancyBits * kStateDim)) / 64, 0);
  for (const Point& p : pts) {
    const std::size_t cell = occupancy_cell<kOccupancyBits>(p);
    occupied_[cell / 64] |= std::uint64_t{1} << (cell % 64);
    const std::size_t coarse = occupancy_cell<kCoarseBits>(p);
    coarse_[coarse / 64] |= std::uint64_t{1} << (coarse % 64);
  }
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  split(pts, ids, tag, order, 0, n, 0, 0, 1, 0);
  fill_hash(pts, ids, tag);
}

std::uint64_t SeedTree::fine_cell(const Point& p, std::uint16_t at[kStateDim]) {
  constexpr float kSide = 1 << kFineBits;
  std::uint64_t cell = 0;
  for (int d = 0; d < kStateDim; ++d) {
    const float t = std::min(p[d] * kSide, kSide - 0.5f);  // p = 1 goes to the last cell
    const auto i = static_cast<std::uint64_t>(t);
    at[d] = static_cast<std::uint16_t>(std::min((t - static_cast<float>(i)) * 65536.0f, 65535.0f));
    cell = (cell << kFineBits) | i;
  }
  return cell;
}

std::uint32_t SeedTree::key_of(std::uint64_t cell) {
  const auto key = static_cast<std::uint32_t>(((cell + 1) * 0x9E3779B97F4A7C15ULL) >> 32);
  return key == 0 ? 1 : key;
}

std::size_t SeedTree::bucket_of(std::uint32_t key) const {
  // The key's low bits are the mix's middle ones, spread well enough.
  return static_cast<std::size_t>(key) & (hash_.size() - 1);
}

void SeedTree::fill_hash(const std::vector<Point>& pts, const std::vector<int>& ids,
                         const std::vector<std::uint32_t>& tags) {
  std::vector<std::uint64_t> cells(pts.size());
  std::vector<std::array<std::uint16_t, kStateDim>> at(pts.size());
  for (std::size_t k = 0; k < pts.size(); ++k) cells[k] = fine_cell(pts[k], at[k].data());
  std::vector<std::uint64_t> distinct = cells;
  std::sort(distinct.begin(), distinct.end());
  const auto n =
      static_cast<std::size_t>(std::unique(distinct.begin(), distinct.end()) - distinct.begin());
  // At most half full, so a probe for an empty cell ends within a bucket
  // or two.
  std::size_t size = 1;
  while (size < 2 * n) size *= 2;
  hash_.assign(size, Bucket{});
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const std::uint32_t key = key_of(cells[k]);
    std::size_t b = bucket_of(key);
    while (hash_[b].key != 0 && hash_[b].key != key) b = (b + 1) & (size - 1);
    Bucket& out = hash_[b];
    out.key = key;
    if (out.id[0] == kFull) continue;
    const int free = static_cast<int>(std::find(out.id, out.id + kPerCell, kNone) - out.id);
    if (free == kPerCell) {
      out.id[0] = kFull;
      continue;
    }
    out.id[free] = ids[k];
    out.tag[free] = tags[k];
    std::copy(at[k].begin(), at[k].end(), out.at[free]);
  }
}

int SeedTree::hashed(std::uint32_t key, const std::uint16_t at[kStateDim], std::size_t first,
                     std::uint32_t* tag) const {
  const std::size_t mask = hash_.size() - 1;
  for (std::size_t b = first;; b = (b + 1) & mask) {
    const Bucket& in = hash_[b];
    if (in.key == 0) return -1;
    if (in.key != key) continue;
    if (in.id[0] == kFull) return -1;
    int best = 0;
    std::int64_t nearest = std::numeric_limits<std::int64_t>::max();
    for (int k = 0; k < kPerCell && in.id[k] != kNone; ++k) {
      std::int64_t s = 0;
      for (int d = 0; d < kStateDim; ++d) {
        const std::int64_t t = static_cast<std::int64_t>(in.at[k][d]) - at[d];
        s += t * t;
      }
      if (s < nearest) nearest = s, best = k;
    }
    if (tag) *tag = in.tag[best];
    return in.id[best];
  }
}

SeedTree::Point SeedTree::scaled(const StateVector& x) const {
  Point p;
  // Clipped: a state outside X maps to X's boundary.
  for (int d = 0; d < kStateDim; ++d) {
    p[d] = static_cast<float>(std::clamp((x(d) - lo_(d)) * per_side_(d), 0.0, 1.0));
  }
  return p;
}

template <int bits>
std::size_t SeedTree::occupancy_cell(const Point& p) {
  // Scaled by a power of two, exactly: a cell of 2^bits a side is the union
  // of the 2^(6k) cells of 2^(bits + k) a side within it.
  constexpr float kSide = 1 << bits;
  std::size_t cell = 0;
  for (int d = 0; d < kStateDim; ++d) {
    const auto i = static_cast<std::size_t>(std::min(p[d] * kSide, kSide - 1.0f));
    cell = (cell << bits) | i;
  }
  return cell;
}

void SeedTree::split(const std::vector<Point>& pts, const std::vector<int>& ids,
                     const std::vector<std::uint32_t>& tags, std::vector<int>& order, int begin,
                     int end, int level, std::size_t b, int j, std::size_t leaf) {
  if (level == depth_) {
    // A leaf keeps at most kBucket points (more reach it only where many
    // share a coordinate; the rest are left out, which costs their states
    // a longer walk), and repeats its first in the slots left over.
    Leaf& out = leaves_[leaf];
    dropped_ += std::max(0, end - begin - kBucket);
    for (int k = 0; k < kBucket && begin < end; ++k) {
      const int src = order[begin + std::min(k, end - begin - 1)];
      out.p[k] = pts[src];
      out.id[k] = ids[src];
      out.tag[k] = tags[src];
    }
    return;
  }
  // Cut the axis the cell's points spread most along, near their median,
  // equal coordinates on one side (median_cut.hpp).
  const int dim =
      widest_axis(order, begin, end, kStateDim, [&](int p, int d) { return pts[p][d]; });
  const int mid = median_cut(order, begin, end, [&](int p) { return pts[p][dim]; });
  // Midway between the two sides' nearest points (a point on the cut
  // would lose the states just below it to the other side), and above the
  // left one's coordinate whatever the rounding.
  float cut = 2.0f;  // nothing goes right
  if (mid < end) {
    cut = pts[order[mid]][dim];
    if (mid > begin) {
      const float below = pts[order[mid - 1]][dim];
      const float half = below + 0.5f * (cut - below);
      if (half > below) cut = half;
    }
  }
  blocks_[b].cut[j] = cut;
  blocks_[b].dim[j] = static_cast<std::uint8_t>(dim);
  for (int side = 0; side < 2; ++side) {
    const int from = side ? mid : begin, to = side ? end : mid;
    int cj = 2 * j + side;
    std::size_t cb = b;
    if ((level + 1) % kBlockLevels == 0) {  // the next level starts a block
      cb = kFanout * b + 1 + static_cast<std::size_t>(cj - kFanout);
      cj = 1;
    }
    split(pts, ids, tags, order, from, to, level + 1, cb, cj, 2 * leaf + side);
  }
}

int SeedTree::seed(const StateVector& x, float max_distance, std::uint32_t* tag) const {
  if (leaves_.empty() || !(max_distance >= 0.0f)) return -1;
  const Point q = scaled(x);
  const std::size_t coarse = occupancy_cell<kCoarseBits>(q);
  if (!(coarse_[coarse / 64] >> (coarse % 64) & 1)) return -1;
  std::uint16_t at[kStateDim];
  const std::uint32_t key = key_of(fine_cell(q, at));
  const std::size_t first = bucket_of(key);
  // The bucket's miss overlaps the occupancy grid's.
  __builtin_prefetch(&hash_[first]);
  const std::size_t cell = occupancy_cell<kOccupancyBits>(q);
  if (!(occupied_[cell / 64] >> (cell % 64) & 1)) return -1;
  if (max_distance >= kFineDiagonal) {
    if (const int id = hashed(key, at, first, tag); id >= 0) return id;
  }
  return descend(q, max_distance, tag);
}

int SeedTree::descend(const Point& q, float max_distance, std::uint32_t* tag) const {
  std::size_t b = 0, leaf = 0;
  for (int level = 0; level < depth_;) {
    const Block& block = blocks_[b];
    int j = 1, l = 0;
    for (; l < kBlockLevels && level < depth_; ++l, ++level) {
      j = 2 * j + (q[block.dim[j]] >= block.cut[j] ? 1 : 0);
    }
    const auto k = static_cast<std::size_t>(j - (1 << l));  // which of the 2^l subtrees
    leaf = (leaf << l) | k;
    b = kFanout * b + 1 + k;
  }
  const Leaf& out = leaves_[leaf];
  int best = 0;
  float nearest = std::numeric_limits<float>::infinity();
  for (int k = 0; k < kBucket; ++k) {
    float s = 0.0f;
    for (int d = 0; d < kStateDim; ++d) {
      const float t = out.p[k][d] - q[d];
      s += t * t;
    }
    if (s < nearest) nearest = s, best = k;
  }
  if (!(nearest <= max_distance * max_distance)) return -1;
  if (tag) *tag = out.tag[best];
  return out.id[best];
}

std::size_t SeedTree::memory_bytes() const {
  return blocks_.size() * sizeof(Block) + leaves_.size() * sizeof(Leaf) +
         occupied_.size() * sizeof(std::uint64_t) + sizeof(coarse_) + hash_.size() * sizeof(Bucket);
}

}  // namespace flatmpc::index::internal
