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

// x rounded to float entry by entry: the state a float controller sees.
// Through a volatile float: GCC 12 at -O3 vectorizes such a loop over a
// fixed 6-vector and drops the rounding of the last two entries (as Eigen
// 3.4.0's x.cast<float>().cast<double>() does at -O2), so the embedded
// workload's library answers and the float export's stored centres were
// taken at states the float code never sees (tests/parameter_test.cpp).
inline double rounded_to_float(double v) {
  volatile float f = static_cast<float>(v);
  return f;
}
template <class Vector>
Vector rounded_to_float(const Vector& x) {
  Vector y = x;
  for (Eigen::Index i = 0; i < y.size(); ++i) y(i) = rounded_to_float(static_cast<double>(x(i)));
  return y;
}

}  // namespace flatmpc::index
