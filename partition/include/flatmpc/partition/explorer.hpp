// The mpQP explorer: computes every full-dimensional critical region of the
// condensed problem by a walk over the graph of active sets (in the spirit of
// ParametricDAQP, Arnstrom and Axehill 2024).
//
// From a seed region, each facet leads to a neighbour candidate: a facet where
// a multiplier vanishes drops that row, a facet where a slack vanishes adds
// it, and when the added row is linearly dependent on the active set, each
// row of its dependency is swapped out in turn. A candidate is a region when
// its rows are independent, it survives the lexicographic tie-break of
// degenerate constant rows (MpqpMaps::lex_positive), and its Chebyshev radius
// exceeds min_radius. Random seeds solved by the online QP restart the walk
// where it could not reach. Work is done breadth-first in rounds, in
// parallel within a round and merged in order, and regions are sorted by
// active set at the end, so the result does not depend on the thread count.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::partition {

struct ExploreProgress {
  long long regions = 0;     // accepted so far
  long long candidates = 0;  // active sets tested so far
  long long open = 0;        // candidates waiting (in a round: of this round)
  double seconds = 0.0;
};

struct ExplorerOptions {
  int threads = 0;                // 0: all cores
  double min_radius = 1e-8;       // thinner regions count as lower-dimensional
  double redundancy_tol = 1e-10;  // a row moving by less than this is redundant
  double constant_tol = 1e-10;    // |rhs| of a constant row below which it ties
  int random_seeds = 500;         // online-QP seeds tried after the walk
  unsigned long long seed = 1;    // of the random seeds (fixed: deterministic)
  long long max_regions = 5'000'000;
  // Called between rounds and about once a second within one, always from
  // the thread that called explore().
  std::function<void(const ExploreProgress&)> progress;

  index::Status is_valid() const;
};

struct BuiltRegion {
  std::vector<int> active;  // sorted rows of G
  std::vector<int> facets;  // sorted candidate row ids of the non-redundant half-spaces
  index::StateVector center = index::StateVector::Zero();  // Chebyshev centre
  double radius = 0.0;                                     // Chebyshev radius
  index::StateVector lower = index::StateVector::Zero();   // bounding box
  index::StateVector upper = index::StateVector::Zero();
};

struct ExploreStats {
  long long candidates = 0;   // active sets evaluated
  long long lps = 0;          // LPs solved
  long long seeds_used = 0;   // random seeds that found a new region
  long long lp_failures = 0;  // candidates dropped because their Chebyshev LP failed (should be 0)
  long long undecided_lps = 0;  // redundancy/box LPs answered conservatively
  double seconds = 0.0;
};

struct ExploreResult {
  std::vector<BuiltRegion> regions;  // sorted by active set
  ExploreStats stats;
};

index::Result<ExploreResult> explore(const index::MpqpMaps& maps, const ExplorerOptions& options);

// The region of one active set, or nullopt when it is not full-dimensional
// (also used by tests to rebuild a region on its own). lps counts LP solves.
std::optional<BuiltRegion> build_region(const index::MpqpMaps& maps, const std::vector<int>& active,
                                        const ExplorerOptions& options, long long* lps);

}  // namespace flatmpc::partition
