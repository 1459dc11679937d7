#include "flatmpc/index/region_points.hpp"

#include <cmath>

#include "box_feasibility.hpp"
#include "flatmpc/index/parallel.hpp"

namespace flatmpc::index {

std::vector<InteriorPoint> region_centres(const ExplicitMpc& mpc) {
  Eigen::VectorXd lo_x, hi_x;
  mpc.problem().mpc.X.axis_bounds(&lo_x, &hi_x);
  const StateVector lo = lo_x, hi = hi_x;
  std::vector<InteriorPoint> out(static_cast<std::size_t>(mpc.num_regions()));
  parallel_for(0, out.size(), 64, [&](std::size_t k) {
    const Region r = mpc.region(static_cast<int>(k));
    const StateVector box_centre = 0.5 * (r.lower + r.upper);
    const Eigen::MatrixXd H = r.H;
    const Eigen::VectorXd h = r.h;
    const internal::BoxFeasibility f = internal::box_feasibility(H, h, lo, hi, box_centre);
    InteriorPoint& p = out[k];
    if (f.outcome == QpOutcome::kOptimal) {
      p.x = f.point;
      p.radius = -f.worst;
    } else {
      p.x = box_centre.cwiseMax(lo).cwiseMin(hi);
    }
  });
  return out;
}

int first_row_hit(const Eigen::VectorXd& rate, const Eigen::VectorXd& slack, double* t) {
  int best = -1;
  double best_t = INFINITY;
  for (Eigen::Index j = 0; j < rate.size(); ++j) {
    if (rate(j) <= 0) continue;
    const double tj = slack(j) / rate(j);
    if (tj < best_t) {
      best_t = tj;
      best = static_cast<int>(j);
    }
  }
  if (t) *t = best_t;
  return best;
}

std::vector<StateVector> facet_points(const ExplicitMpc& mpc, int id, const StateVector& centre,
                                      double inset) {
  const Region r = mpc.region(id);
  std::vector<StateVector> out;
  const Eigen::VectorXd slack = r.h - r.H * centre;
  for (Eigen::Index i = 0; i < r.H.rows(); ++i) {
    const StateVector dir = r.H.row(i).transpose();
    const Eigen::VectorXd rate = r.H * dir;
    double t = INFINITY;
    for (Eigen::Index k = 0; k < r.H.rows(); ++k) {
      if (rate(k) > 1e-12) t = std::min(t, std::max(slack(k), 0.0) / rate(k));
    }
    if (!std::isfinite(t)) continue;
    out.push_back(centre + (1.0 - inset) * t * dir);
  }
  return out;
}

bool near_feasible_boundary(const Locator& loc, const StateVector& x, bool inside, double step) {
  for (int i = 0; i < kStateDim; ++i) {
    for (const double sign : {-1.0, 1.0}) {
      StateVector y = x;
      y(i) += sign * step;
      if ((loc.locate(y) >= 0) != inside) return true;
    }
  }
  return false;
}

}  // namespace flatmpc::index
