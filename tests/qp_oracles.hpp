// KKT residuals of  min 1/2 z'Hz + f'z  s.t.  G z <= b, the oracle for every
// QP answer in the suite.
#pragma once

#include <Eigen/Core>
#include <algorithm>

namespace flatmpc::testing {

struct KktResiduals {
  double stationarity = 0;     // |Hz + f + G'l|_inf
  double primal = 0;           // max(G z - b, 0)
  double dual = 0;             // max(-l, 0)
  double complementarity = 0;  // max |l_i (G_i z - b_i)|

  double worst() const { return std::max({stationarity, primal, dual, complementarity}); }
};

inline KktResiduals kkt_residuals(const Eigen::MatrixXd& H, const Eigen::VectorXd& f,
                                  const Eigen::MatrixXd& G, const Eigen::VectorXd& b,
                                  const Eigen::VectorXd& z, const Eigen::VectorXd& l) {
  KktResiduals r;
  r.stationarity = (H * z + f + G.transpose() * l).cwiseAbs().maxCoeff();
  const Eigen::VectorXd slack = G * z - b;
  if (slack.size() > 0) {
    r.primal = std::max(0.0, slack.maxCoeff());
    r.dual = std::max(0.0, -l.minCoeff());
    r.complementarity = l.cwiseProduct(slack).cwiseAbs().maxCoeff();
  }
  return r;
}

}  // namespace flatmpc::testing
