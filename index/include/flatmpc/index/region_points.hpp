// Adversarial states for a point-location structure: one interior point of
// every region (its Chebyshev centre) and points just inside its facets.
// Uniform samples hardly visit the small regions near the corners of X,
// where several constraints are active at once; these states visit every
// region, so a locator's or the C export's worst case is measured where it
// is, not where sampling is easy (issue 26: `flatmpc bench`'s per_region
// workload, scripts/embedded.sh's adversarial classes, the export's tests).
//
// Deterministic: the same store gives the same points, whatever the thread
// count. Thread-safety: pure functions of the ExplicitMpc.
#pragma once

#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/locator.hpp"

namespace flatmpc::index {

struct InteriorPoint {
  StateVector x = StateVector::Zero();
  // The largest ball about x inside the region (its rows are unit), or a
  // negative value when the LP could not show one (x is then the region's
  // box centre clipped into X, possibly outside the region).
  double radius = -1.0;
};

// The Chebyshev centre of every region (within X), in region order: the LP
// min t s.t. H x - t <= h, x in X, by the certified small LP of
// box_feasibility.hpp.
std::vector<InteriorPoint> region_centres(const ExplicitMpc& mpc);

// For region id with centre c (from region_centres): per facet row i the
// point where the ray from c along the row's normal first meets a row of
// the region, moved back towards c by inset (relative to the way from c,
// so the point stays inside). A point just inside a facet (row i's own or
// one that blocks the ray first). Empty for a region without rows.
// Where a ray x(t) = c + t d first leaves {H x <= h}, given the rates
// rate = H d and the slacks slack = h - H c: the row with the least
// slack(j) / rate(j) over rate(j) > 0, that t in *t (INFINITY and -1 when
// the ray never leaves).
int first_row_hit(const Eigen::VectorXd& rate, const Eigen::VectorXd& slack, double* t = nullptr);

std::vector<StateVector> facet_points(const ExplicitMpc& mpc, int id, const StateVector& centre,
                                      double inset = 1e-3);

// Whether a step of `step` along some axis changes x's status (inside some
// region or not, as loc finds it; `inside` is x's own): x lies within
// `step` of the feasible set's boundary. Where `step` is the float export's
// resolution (1e-6), SPEC section 2's tolerance (1e-7) lets the float
// answer's status go either way there: scripts/embedded.sh's exempt states
// and c_export_test's float checks count such a state apart.
bool near_feasible_boundary(const Locator& loc, const StateVector& x, bool inside, double step);

}  // namespace flatmpc::index
