// The coverage certificate of a partition: every facet of every region is
// either on the boundary of the feasible set or has stored regions beyond it.
//
// For each facet (a half-space of a region other than the parameter box
// X), points are taken on it: its centre (the centre of the largest ball
// inside the facet, within its hyperplane, one LP) and points part of the way
// from the centre towards the facet's edges, along an orthonormal basis of
// the hyperplane (both signs). Each is moved a short step outside the region;
// there some stored region must hold it (within the boundary tolerance of
// SPEC section 2), or the QP must be infeasible with the constraints
// tightened by feasibility.margin. A point that fails both is uncovered: a
// feasible state no region holds (a hole), returned with the QP's optimal
// active set there so that the builder can seed its walk with it.
//
// Random sampling cannot find a hole of radius 1e-3 in 6-D; this can, since
// a missing region shares a facet with a stored one (the partition is
// connected through its facets).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/status.hpp"
#include "flatmpc/partition/feasible_set.hpp"

namespace flatmpc::partition {

struct CoverageOptions {
  // Distance of a checked point beyond its facet (m or m/s, unit normal):
  // above the boundary tolerance (1e-7), so the region itself no longer
  // holds the point, and far below the regions' sizes.
  double step_out = 1e-6;
  // Hyperplane directions probed per facet besides its centre (each with
  // both signs); 5 is a full basis of a facet in 6-D.
  int directions = 5;
  // How far towards the facet's edge a probe goes (share of the distance
  // from the centre to the edge along its direction).
  double edge_share = 0.8;
  // Facets narrower than this (the largest ball inside them, within their
  // hyperplane) are lower-dimensional contacts: skipped and counted.
  double min_facet_radius = 1e-9;
  // Whether a state beyond a facet is feasible (FeasibleSetOracle): with
  // every row tightened by feasibility.margin (round-off at the feasible
  // set's boundary is not a hole), by feasibility.qp (a solve that reaches
  // its iteration limit decides nothing), then, with
  // feasibility.simplex_fallback, by GLPK (off: undecided points stay
  // unknown).
  FeasibilityOptions feasibility;
  int threads = 0;  // 0: all cores
  // Uncovered points returned in full (all are counted).
  int max_reported = 100000;
  // Called about once a second from the calling thread: regions done, total.
  std::function<void(long long done, long long total)> progress;

  index::Status is_valid() const;
};

struct UncoveredPoint {
  index::ParamVector x;
  int region = -1;          // the region whose facet it lies beyond
  int facet = -1;           // the candidate row id of that facet
  std::vector<int> active;  // the QP's optimal active set at x
};

struct CoverageReport {
  long long regions = 0;             // regions whose facets were checked
  long long facets = 0;              // facets checked (box facets excluded)
  long long thin_facets = 0;         // skipped: narrower than min_facet_radius
  long long facet_points = 0;        // points checked beyond facets
  long long by_neighbor = 0;         // held by the region across the facet (the move rule)
  long long by_other = 0;            // held by another region
  long long boundary = 0;            // the QP is infeasible there: the feasible set ends
  long long uncovered = 0;           // feasible, and no region holds it
  long long lp_failures = 0;         // facet centres that could not be computed (counted as
                                     // uncovered facets: the certificate does not hold)
  long long unknown = 0;             // points neither the QP nor GLPK's simplex decided: not shown
                                     // feasible or infeasible, so the certificate does not hold
  long long decided_by_simplex = 0;  // points the QP left undecided and the simplex decided
  std::vector<UncoveredPoint> uncovered_points;  // in region, facet, probe order
  double seconds = 0.0;
  bool ok() const { return uncovered == 0 && lp_failures == 0 && unknown == 0; }
};

// Checks the facets of the regions listed in `regions` (all when empty).
// Deterministic: the report does not depend on the thread count.
index::Result<CoverageReport> certify_coverage(const index::ExplicitMpc& mpc,
                                               const CoverageOptions& options,
                                               const std::vector<int>& regions = {});
// The same for a problem of kind mpqp or lti.
index::Result<CoverageReport> certify_coverage(const index::ExplicitSolution& solution,
                                               const CoverageOptions& options,
                                               const std::vector<int>& regions = {});

}  // namespace flatmpc::partition
