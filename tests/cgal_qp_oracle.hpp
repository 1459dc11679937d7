// CGAL's exact QP solver (Gmpzf arithmetic) as an independent oracle.
#pragma once

#include <CGAL/Gmpzf.h>
#include <CGAL/QP_functions.h>
#include <CGAL/QP_models.h>

#include <Eigen/Core>

namespace flatmpc::testing {

struct ExactQpAnswer {
  bool optimal = false;
  bool infeasible = false;
  Eigen::VectorXd z;
};

// min 1/2 z'Hz + f'z s.t. G z <= b, all variables free.
inline ExactQpAnswer solve_exactly(const Eigen::MatrixXd& H, const Eigen::VectorXd& f,
                                   const Eigen::MatrixXd& G, const Eigen::VectorXd& b) {
  using Program = CGAL::Quadratic_program<double>;
  const int n = static_cast<int>(H.rows());
  Program qp(CGAL::SMALLER, false, 0, false, 0);
  for (int i = 0; i < G.rows(); ++i) {
    for (int j = 0; j < n; ++j) {
      if (G(i, j) != 0.0) qp.set_a(j, i, G(i, j));
    }
    qp.set_b(i, b(i));
  }
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j <= i; ++j) {
      if (H(i, j) != 0.0) qp.set_d(i, j, H(i, j));  // CGAL's D is H/2; set_d takes 2D
    }
    qp.set_c(i, f(i));
  }
  const CGAL::Quadratic_program_solution<CGAL::Gmpzf> s =
      CGAL::solve_quadratic_program(qp, CGAL::Gmpzf());
  ExactQpAnswer out;
  out.optimal = s.is_optimal();
  out.infeasible = s.is_infeasible();
  if (out.optimal) {
    out.z.resize(n);
    int i = 0;
    for (auto it = s.variable_values_begin(); it != s.variable_values_end(); ++it, ++i) {
      out.z(i) = CGAL::to_double(*it);
    }
  }
  return out;
}

}  // namespace flatmpc::testing
