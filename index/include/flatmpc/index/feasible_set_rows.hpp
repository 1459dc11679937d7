// Supporting half-spaces of a store's feasible set K (the union of its
// regions; convex: the projection of {(x, z) : G z <= w + S x}), a x <= b
// with |a| = 1, taken from the facets of regions that lie on its boundary:
// no region across by the move rule, and the QP infeasible just beyond a
// point well inside the facet (where a ray from the region's interior point
// leaves through it, every other row 1e-5 away). A flat piece of K's
// boundary spans a supporting hyperplane, so each half-space holds K whole:
// a state beyond one lies outside every region. A facet of K that no probe
// finds only leaves some outside states undecided by the rows. Duplicates
// (to 1e-9) are merged.
//
// Used by the C export (FMPC_KROWS) and by the grid locator, which tells a
// state outside K so without its segment walks and R-tree query.
#pragma once

#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"

namespace flatmpc::index {

using FeasibleSetRow = Eigen::Matrix<double, 1, kStateDim + 1>;  // a, then b

// centres[r]: an interior point of region r (its Chebyshev centre), or NaN
// where there is none (the region is then not probed).
std::vector<FeasibleSetRow> feasible_set_rows(const ExplicitMpc& mpc,
                                              const std::vector<StateVector>& centres);

}  // namespace flatmpc::index
