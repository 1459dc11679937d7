// Regions that share a law. Critical regions with different active sets can
// carry the same affine law (a degenerate row that changes the set but not
// the optimum), and many more share the first move v*_0 = F x + mu, the only
// part a vehicle applies. The counts explain a region count (the paper's
// 19,612 against ours) and let compact tables store each law once.
#pragma once

#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"

namespace flatmpc::index {

struct DistinctLaws {
  int plans = 0;        // distinct whole plans z* = Fz x + fz (hence costs)
  int first_moves = 0;  // distinct first moves (F, mu)
  // Per region: the index of its first move among the distinct ones, in
  // order of first appearance by region id.
  std::vector<int> first_move_of_region;
};

// Laws are equal when every coefficient agrees to within tol (absolute, on
// the SI-unit coefficients). Deterministic; O(regions log regions).
// Whole plans are solved from the active sets (ExplicitMpc keeps only first
// moves).
DistinctLaws distinct_laws(const ExplicitMpc& mpc, double tol = 1e-9);

}  // namespace flatmpc::index
