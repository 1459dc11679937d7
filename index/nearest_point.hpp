// Internal to the index library: the point of a polytope {z : G z <= b}
// nearest to a given state, by the least-distance problem on the project's
// QP solver. The locators use it to find points on facets and to decide
// whether a region meets a cell.
#pragma once

#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/qp_solver.hpp"

namespace flatmpc::index {

struct NearestPoint {
  // kOptimal: point is the nearest point; kInfeasible: the polytope is empty
  // (a proof was found); kIterationLimit: unsure (also when G is unusable).
  QpOutcome outcome = QpOutcome::kIterationLimit;
  StateVector point = StateVector::Zero();
};

inline NearestPoint nearest_point(const Eigen::MatrixXd& G, const Eigen::VectorXd& b,
                                  const StateVector& to) {
  QpOptions options;
  options.precompute_gram = false;  // one solve per problem
  auto solver = DenseQpSolver::create(Eigen::MatrixXd::Identity(kStateDim, kStateDim), G, options);
  NearestPoint out;
  if (!solver) return out;
  out.outcome = solver.value().solve(-to, b);
  if (out.outcome == QpOutcome::kOptimal) out.point = solver.value().z();
  return out;
}

}  // namespace flatmpc::index
