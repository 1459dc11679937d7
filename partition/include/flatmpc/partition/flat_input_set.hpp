// Construction of S_v, the polytopic inner approximation of the yaw-free
// feasible set V* (SPEC section 1; the first author's public construction).
#pragma once

#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::partition {

// Relative tolerance for S_v inside V* (SPEC: 1e-9).
inline constexpr double kFlatSetTolerance = 1e-9;

// Builds S_v for (s1, s2): the convex hull (CGAL, exact predicates) of the apex
// (0, 0, -g), the rim and the cap points; coplanar triangles merged into one
// facet; rows H v <= h unit-normalised and sorted canonically. Vertices are the
// hull's extreme points, sorted. Fails when s1 < 4 or s2 < 1 (no 3-D hull),
// when the model is invalid, or when a vertex leaves V* by more than
// kFlatSetTolerance (relative).
index::Result<index::FlatInputSet> build_flat_input_set(const index::Model& model, int s1, int s2);

}  // namespace flatmpc::partition
