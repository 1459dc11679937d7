#include "flatmpc/index/problem.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace flatmpc::index {

const char* to_string(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument:
      return "invalid_argument";
    case ErrorCode::kBadConfig:
      return "bad_config";
    case ErrorCode::kIo:
      return "io_error";
    case ErrorCode::kCorrupt:
      return "corrupt";
    case ErrorCode::kUnsupported:
      return "unsupported";
  }
  return "unknown";
}

double Polytope::max_violation(const Eigen::Ref<const Eigen::VectorXd>& y) const {
  if (H.rows() == 0) return -INFINITY;
  return (H * y - h).maxCoeff();
}

void Polytope::axis_bounds(Eigen::VectorXd* lower, Eigen::VectorXd* upper) const {
  lower->setConstant(dim(), -INFINITY);
  upper->setConstant(dim(), INFINITY);
  for (Eigen::Index r = 0; r < H.rows(); ++r) {
    Eigen::Index nonzero = 0, axis = -1;
    for (Eigen::Index c = 0; c < H.cols(); ++c) {
      if (H(r, c) != 0.0) {
        ++nonzero;
        axis = c;
      }
    }
    if (nonzero != 1) continue;
    const double bound = h(r) / H(r, axis);
    if (H(r, axis) > 0) {
      (*upper)(axis) = std::min((*upper)(axis), bound);
    } else {
      (*lower)(axis) = std::max((*lower)(axis), bound);
    }
  }
}

Eigen::Matrix<double, kStateDim, kStateDim> state_matrix(const Model& model) {
  Eigen::Matrix<double, kStateDim, kStateDim> A = Eigen::Matrix<double, 6, 6>::Identity();
  A.topRightCorner<3, 3>() = model.Ts * Eigen::Matrix3d::Identity();
  return A;
}

Eigen::Matrix<double, kStateDim, kInputDim> input_matrix(const Model& model) {
  Eigen::Matrix<double, kStateDim, kInputDim> B;
  B.topRows<3>() = 0.5 * model.Ts * model.Ts * Eigen::Matrix3d::Identity();
  B.bottomRows<3>() = model.Ts * Eigen::Matrix3d::Identity();
  return B;
}

Polytope box_polytope(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  const Eigen::Index n = lower.size();
  Polytope p;
  p.H.setZero(2 * n, n);
  p.h.resize(2 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    p.H(i, i) = 1.0;
    p.h(i) = upper(i);
    p.H(n + i, i) = -1.0;
    p.h(n + i) = -lower(i);
  }
  return p;
}

Result<Eigen::MatrixXd> solve_dare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                   const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R) {
  // Fixed-point iteration of the Riccati difference equation from P = Q. It
  // converges monotonically for stabilisable (A, B) and detectable (A, Q^1/2);
  // the horizon of a few thousand steps is far beyond what these models need.
  constexpr int kMaxIterations = 100000;
  constexpr double kRelTol = 1e-13;
  Eigen::MatrixXd P = Q;
  for (int it = 0; it < kMaxIterations; ++it) {
    const Eigen::MatrixXd BtP = B.transpose() * P;
    const Eigen::MatrixXd K = (R + BtP * B).ldlt().solve(BtP * A);
    Eigen::MatrixXd next = Q + A.transpose() * P * A - A.transpose() * P * B * K;
    next = 0.5 * (next + next.transpose());
    if (!next.allFinite()) break;
    const double change = (next - P).cwiseAbs().maxCoeff();
    P = std::move(next);
    if (change <= kRelTol * P.cwiseAbs().maxCoeff()) return P;
  }
  return make_error(ErrorCode::kBadConfig,
                    "terminal_cost: the discrete Riccati equation did not converge");
}

}  // namespace flatmpc::index
