// Vectors of a multi-parametric QP's parameter th (the quadcopter's state x,
// or any other problem's parameter, SPEC section 13): the dimension is known
// at run time, at most kMaxParameters, and the storage is inline (no heap), so
// a parameter costs what a fixed 6-vector costs to pass around.
#pragma once

#include <Eigen/Core>

namespace flatmpc::index {

// Limits of a problem flatmpc builds (SPEC section 13); a configuration beyond
// them is refused in one line.
inline constexpr int kMaxParameters = 16;
inline constexpr int kMaxDecisions = 64;
inline constexpr int kMaxConstraints = 512;

using ParamVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxParameters, 1>;
using ParamRow = Eigen::Matrix<double, 1, Eigen::Dynamic, Eigen::RowMajor, 1, kMaxParameters>;
// Half-spaces over th, one per row.
using RowMatrixX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace flatmpc::index
