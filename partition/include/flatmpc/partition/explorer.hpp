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
#include <chrono>
#include <functional>
#include <optional>
#include <unordered_set>
#include <vector>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/qp_solver.hpp"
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
  // A constant row (one that does not depend on x) ties when
  // |rhs| <= constant_tol + constant_rel_tol * rhs_scale (ActiveSetLaw): its
  // round-off grows with the terms summed to form it. An absolute test alone
  // once rejected a region of the paper's setup whose identically zero
  // multiplier came out as -1.08e-10 from terms of 2e3 (a hole of radius 7e-4).
  double constant_tol = 1e-10;
  double constant_rel_tol = 1e-10;
  int random_seeds = 500;       // online-QP seeds tried after the walk
  unsigned long long seed = 1;  // of the random seeds (fixed: deterministic)
  long long max_regions = 5'000'000;
  // Called between rounds and about once a second within one, always from
  // the thread that called explore().
  std::function<void(const ExploreProgress&)> progress;

  index::Status is_valid() const;
};

struct BuiltRegion {
  std::vector<int> active;    // sorted rows of G
  std::vector<int> facets;    // sorted candidate row ids of the non-redundant half-spaces
  index::ParamVector center;  // Chebyshev centre
  double radius = 0.0;        // Chebyshev radius
  index::ParamVector lower;   // bounding box
  index::ParamVector upper;
};

struct ExploreStats {
  long long candidates = 0;   // active sets evaluated
  long long lps = 0;          // LPs solved
  long long seeds_used = 0;   // random seeds that found a new region
  long long lp_failures = 0;  // candidates dropped because their Chebyshev LP failed (should be 0)
  long long adopted = 0;      // regions kept by adopt_region_at()
  long long undecided_lps = 0;  // redundancy/box LPs answered conservatively
  double seconds = 0.0;
};

struct ExploreResult {
  std::vector<BuiltRegion> regions;  // sorted by active set
  ExploreStats stats;
};

// The walk itself, resumable: seed it, run it until no candidate is left,
// seed it again (the builder's coverage certificate seeds it with the states
// it finds uncovered), and take the regions sorted by active set.
// Not thread-safe (it runs its own worker threads inside run()).
class Explorer {
 public:
  // Fails when the options are invalid or the QP cannot be set up.
  static index::Result<Explorer> create(const index::MpqpMaps& maps,
                                        const ExplorerOptions& options);

  // Queues the optimal active set of the QP at x, unless it was seen before.
  // False when the QP is infeasible at x or the set is not new.
  bool seed_at(const index::ParamVector& x);
  // For a state the certificate found in no region although the QP is
  // feasible there, when seed_at() has nothing new to try: the optimal
  // active set at x was visited, but it lost a lexicographic tie to sets
  // that were themselves rejected (chains of ties among several constant
  // rows, seen at Np = 4). Its region is kept if it is full-dimensional and
  // holds x strictly; no other region can overlap it, since every set that
  // describes the same region was turned down. When it does not hold x,
  // the same is tried for the sets seed_tight_sets_at() queues, once they
  // were visited (at Np = 5 the set holding x is the working set with a
  // tight row swapped in, tied with two rows that point to sets which hold
  // nothing). False otherwise.
  bool adopt_region_at(const index::ParamVector& x);
  // For a state in no region where the optimum is primal degenerate: rows
  // tight at the QP's plan that its working set leaves out (Np = 5: a 13th
  // tight row beside 12 in the set). The region holding x may need one of
  // them, and no walk may reach it: its neighbours' moves name other sets.
  // Queues, if not seen before, the working set with each such row added,
  // and with each such row swapped for one of the set's. Returns how many
  // sets were queued (0 when the QP is infeasible at x).
  int seed_tight_sets_at(const index::ParamVector& x);
  // Explores until no candidate is left.
  index::Status run();
  // run(), then options.random_seeds random states of the domain (fixed
  // seed), each seeding run() again whenever the walk ran dry.
  index::Status run_with_random_seeds();
  // The whole walk: seeded at the domain's Chebyshev centre, then
  // run_with_random_seeds().
  index::Status run_from_domain();

  long long regions() const { return static_cast<long long>(result_.regions.size()); }
  const ExploreStats& stats() const { return result_.stats; }
  ExploreProgress progress() const;
  // The regions so far, sorted by active set (independent of the thread count).
  ExploreResult sorted_result() const;

 private:
  Explorer(const index::MpqpMaps& maps, const ExplorerOptions& options,
           index::DenseQpSolver solver);
  index::Status run_round();
  // The QP's optimal active set at x, or nullopt when the QP is infeasible.
  std::optional<std::vector<int>> optimal_active_set(const index::ParamVector& x);
  // After optimal_active_set(x) found `working`: that set with each row tight
  // at the plan but outside it added, and swapped for each of its rows
  // (sorted sets, in a fixed order, duplicates possible).
  std::vector<std::vector<int>> tight_variants(const index::ParamVector& x,
                                               const std::vector<int>& working) const;
  // Keeps the region of a visited, rejected set a if, ties kept, it is
  // full-dimensional and holds x strictly (adopt_region_at()).
  bool adopt(const std::vector<int>& a, const index::ParamVector& x);

  const index::MpqpMaps* maps_;
  ExplorerOptions options_;
  index::DenseQpSolver solver_;
  int threads_ = 1;
  std::chrono::steady_clock::time_point t0_;
  std::unordered_set<std::vector<int>, index::ActiveSetHash> visited_;
  std::unordered_set<std::vector<int>, index::ActiveSetHash>
      accepted_;  // active sets of result_.regions
  std::vector<std::vector<int>> frontier_;
  ExploreResult result_;
};

// Explorer::run_from_domain(), then the regions sorted by active set.
index::Result<ExploreResult> explore(const index::MpqpMaps& maps, const ExplorerOptions& options);

// The region of one active set, or nullopt when it is not full-dimensional
// (also used by tests to rebuild a region on its own). lps counts LP solves.
std::optional<BuiltRegion> build_region(const index::MpqpMaps& maps, const std::vector<int>& active,
                                        const ExplorerOptions& options, long long* lps);

}  // namespace flatmpc::partition
