// Checks of a loaded explicit MPC against the online QP and against the
// invariants of a partition. Used by `flatmpc verify` and by the tests.
#pragma once

#include <functional>
#include <string>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/explicit_solution.hpp"

namespace flatmpc::partition {

struct VerifyOptions {
  long long samples = 10000;    // states checked (random and near the boundary)
  double boundary_share = 0.3;  // fraction placed within 1e-5 of the feasible set's boundary
  double law_tol = 1e-6;        // inf-norm on the plan z (SPEC section 2)
  unsigned long long seed = 1;
  std::function<void(long long done, long long total)> progress;
};

struct VerifyReport {
  long long samples = 0, feasible = 0, infeasible = 0, near_boundary = 0;
  long long mismatches = 0;
  // Feasible states outside every region that lose feasibility when the
  // constraints are tightened by 1e-6: boundary cases, not holes.
  long long boundary_tolerated = 0;
  double worst_law_error = 0.0;
  std::string first_failure;  // empty when none
  bool ok() const { return mismatches == 0; }
};

// Each sampled state is held against the online QP solver: the located
// region's plan within law_tol of the QP's, and "outside" exactly where the
// QP is infeasible, except within the boundary tolerance of a region.
VerifyReport verify_against_qp(const index::ExplicitMpc& mpc, const VerifyOptions& options);
// The same for a problem of kind mpqp or lti: the answer's entries of z
// within law_tol (relative to the plan's size above 1).
VerifyReport verify_against_qp(const index::ExplicitSolution& solution,
                               const VerifyOptions& options);

struct InvariantReport {
  long long regions = 0;
  double min_radius = 0.0;            // smallest Chebyshev radius (must be > 0)
  long long facet_neighbors = 0;      // facets with a region named across (the move rule)
  long long misplaced_neighbors = 0;  // ... where that region does not share the facet
  long long overlaps = 0;             // sampled states strictly inside two regions
  long long uncovered = 0;            // sampled feasible states in no region
  long long law_mismatches = 0;       // region centres where the law differs from the QP
  bool setup_failed = false;          // the online QP could not be made: nothing was checked
  std::string first_failure;
  bool ok() const {
    return !setup_failed && min_radius > 0 && misplaced_neighbors == 0 && overlaps == 0 &&
           uncovered == 0 && law_mismatches == 0;
  }
};

InvariantReport check_invariants(const index::ExplicitMpc& mpc, long long samples,
                                 unsigned long long seed = 2);

}  // namespace flatmpc::partition
