// A k-d search tree over the parameter box with a bounded worst case: each
// leaf cell lists every region that can hold a state of the cell (within
// the boundary tolerance), so a query descends the tree (at most max_depth
// comparisons) and tests at most the leaf's regions (at most max_leaf_rows
// half-space rows in all). In the spirit of the binary search tree of
// Tondel, Johansen and Bemporad (2003), with axis-aligned cuts chosen by a
// volume-weighted cost, and the exact membership of a region in a cell
// decided by a small least-distance problem (the project's QP solver).
//
// Thread-safety: immutable after construction; locate() is const.
#pragma once

#include <cstdint>

#include "flatmpc/index/locator.hpp"

namespace flatmpc::index {

struct TreeOptions {
  // A cell listing at most this many regions becomes a leaf.
  int leaf_size = 1;
  // No path is longer than this many cuts.
  int max_depth = 24;
  // The cost of one cut on the way down, in tests of a region: a cell is cut
  // only while the expected number of regions tested (volume-weighted over
  // its two halves) plus this stays below the cell's own count.
  double cut_cost = 0.5;
  // A cell is cut only while its share of X's volume times (regions - 1)
  // is at least this: the expected tests a cut could save a uniform query.
  double min_gain = 1e-4;
  // Cuts that do not pay for themselves are still tried this many times in a
  // row on one path (a later cut may separate what this one could not).
  int max_stalls = 2;
  // The tree stops growing (remaining cells become leaves) at this size.
  long long max_nodes = 1LL << 22;
};

struct TreeShape {
  long long nodes = 0;
  long long leaves = 0;
  long long entries = 0;           // region ids over all leaves
  int depth = 0;                   // longest root-to-leaf path (cuts)
  int max_leaf = 0;                // most regions in one leaf
  long long max_leaf_rows = 0;     // most half-space rows to test in one leaf
  long long membership_tests = 0;  // least-distance problems solved to build
  double build_seconds = 0.0;
};

class TreeLocator final : public Locator {
 public:
  explicit TreeLocator(const ExplicitMpc& mpc, const TreeOptions& options = {});
  std::string name() const override { return "tree"; }
  int locate(const StateVector& x, int hint = -1, LocateStats* stats = nullptr) const override;
  std::size_t memory_bytes() const override;
  const TreeShape& shape() const { return shape_; }

 private:
  struct Node {
    double cut = 0.0;         // internal: x(dim) <= cut goes to child, else child + 1
    std::int32_t dim = -1;    // -1: leaf
    std::uint32_t index = 0;  // internal: first child; leaf: first entry
    std::uint32_t count = 0;  // leaf: entries
  };
  class Builder;

  const ExplicitMpc& mpc_;
  StateVector lo_, hi_;  // the root cell; states outside it go to linear search
  std::vector<Node> nodes_;
  std::vector<std::int32_t> entries_;
  TreeShape shape_;
};

}  // namespace flatmpc::index
