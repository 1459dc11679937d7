// The test oracle for a region's law: the plan of an active set A at x from
// the whole KKT system of the condensed mpQP,
//   [H G_A'; G_A 0] [z; lam] = [-F x; w_A + S_A x],
// solved by full-pivot LU in long double. It uses nothing of the library's
// least-distance form (M = G R^{-1}, the Gram matrix), so it checks the
// library's derivation, not a copy of it.
#pragma once

#include <Eigen/LU>
#include <span>

#include "flatmpc/index/mpqp.hpp"

namespace flatmpc::testing {

inline Eigen::Matrix<long double, Eigen::Dynamic, 1> exact_plan(const index::CondensedMpqp& q,
                                                                std::span<const int> active,
                                                                const index::StateVector& x) {
  using Mat = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
  const int n = q.num_decisions(), k = static_cast<int>(active.size());
  Mat K = Mat::Zero(n + k, n + k);
  Eigen::Matrix<long double, Eigen::Dynamic, 1> rhs(n + k);
  const Eigen::Matrix<long double, index::kStateDim, 1> xl = x.cast<long double>();
  K.topLeftCorner(n, n) = q.H.cast<long double>();
  rhs.head(n) = -(q.F.cast<long double>() * xl);
  for (int i = 0; i < k; ++i) {
    K.block(n + i, 0, 1, n) = q.G.row(active[i]).cast<long double>();
    K.block(0, n + i, n, 1) = q.G.row(active[i]).transpose().cast<long double>();
    rhs(n + i) =
        static_cast<long double>(q.w(active[i])) + q.S.row(active[i]).cast<long double>().dot(xl);
  }
  return K.fullPivLu().solve(rhs).head(n);
}

}  // namespace flatmpc::testing
