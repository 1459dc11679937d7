#include "flatmpc/index/feasible_set_rows.hpp"

#include <cmath>

#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/region_points.hpp"

namespace flatmpc::index {

std::vector<FeasibleSetRow> feasible_set_rows(const ExplicitMpc& mpc,
                                              const std::vector<StateVector>& centres) {
  const CondensedMpqp& q = mpc.mpqp();
  auto qp = DenseQpSolver::create(q.H, q.G);
  std::vector<FeasibleSetRow> rows;
  if (!qp) return rows;
  for (int id = 0; id < mpc.num_regions(); ++id) {
    const Region r = mpc.region(id);
    if (static_cast<std::size_t>(id) >= centres.size()) break;
    const StateVector& centre = centres[static_cast<std::size_t>(id)];
    if (std::isnan(centre(0))) continue;
    const Eigen::VectorXd slack = r.h - r.H * centre;
    for (size_t fi = 0; fi < r.facets.size(); ++fi) {
      const Eigen::Index f = static_cast<Eigen::Index>(fi);
      if (r.facets[fi] >= q.num_constraints() || r.facet_neighbor[fi] >= 0) continue;
      const Eigen::Matrix<double, 1, kStateDim> a = r.H.row(f);
      bool found = false;
      StateVector foot;
      for (int t = -1; t < 2 * kStateDim && !found; ++t) {
        StateVector dir = a.transpose();
        if (t >= 0) dir(t / 2) += t % 2 ? -0.5 : 0.5;
        double best_t = INFINITY;
        const int best = first_row_hit(r.H * dir, slack, &best_t);
        if (best != f || !std::isfinite(best_t)) continue;
        foot = centre + best_t * dir;
        const Eigen::VectorXd room = r.h - r.H * foot;
        found = true;
        for (Eigen::Index k = 0; k < room.size(); ++k) {
          if (k != f && room(k) < 1e-5) found = false;
        }
      }
      if (!found) continue;
      const StateVector beyond = foot + 1e-6 * a.transpose();
      if (qp.value().solve(q.F * beyond, q.w + q.S * beyond) != QpOutcome::kInfeasible) continue;
      FeasibleSetRow row;
      row << a, r.h(f);
      bool seen = false;
      for (const auto& e : rows) seen = seen || (e - row).cwiseAbs().maxCoeff() < 1e-9;
      if (!seen) rows.push_back(row);
    }
  }
  return rows;
}

}  // namespace flatmpc::index
