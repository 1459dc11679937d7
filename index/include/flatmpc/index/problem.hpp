// The problem definition: the quadcopter's translational model, its input
// constraints, the flat-input set S_v and the MPC setup (SPEC section 1).
//
// Units are SI throughout: m, m/s, m/s^2, rad, s. The state is
// x = [x, y, z, vx, vy, vz] in the world frame; the flat input v (m/s^2) is the
// commanded acceleration. A Problem is plain data: it is built and validated by
// partition::load_config() (which also constructs S_v) or read from a store.
#pragma once

#include <Eigen/Core>
#include <string>

#include "flatmpc/index/status.hpp"

namespace flatmpc::index {

inline constexpr int kStateDim = 6;  // x, y, z, vx, vy, vz
inline constexpr int kInputDim = 3;  // flat input v (m/s^2)

using StateVector = Eigen::Matrix<double, kStateDim, 1>;
using InputVector = Eigen::Matrix<double, kInputDim, 1>;

// Translational dynamics x+ = A x + B h_psi(u) (paper eq. 1-3).
struct Model {
  double Ts = 0.1;          // sampling time, s
  double g = 9.81;          // gravity, m/s^2
  double Tmax = 14.2245;    // maximal normalised thrust, m/s^2 (1.45 g)
  double eps_max = 0.1745;  // bound on |roll| and |pitch|, rad
};

// A polytope {y : H y <= h}; rows are unit-normalised where documented.
struct Polytope {
  Eigen::MatrixXd H;
  Eigen::VectorXd h;

  int rows() const { return static_cast<int>(H.rows()); }
  int dim() const { return static_cast<int>(H.cols()); }
  // Largest violation max_i (H_i y - h_i); <= 0 means inside.
  // (A Ref: a ParamVector or a fixed 6-vector is read in place, not copied
  // into a heap vector on every answer.)
  double max_violation(const Eigen::Ref<const Eigen::VectorXd>& y) const;
  // The bounds implied by the axis-aligned rows (+-e_i' y <= h); a
  // coordinate no such row bounds gets -inf / +inf. For the parameter box X
  // (always a box, see partition/config) these are its lower and upper ends.
  void axis_bounds(Eigen::VectorXd* lower, Eigen::VectorXd* upper) const;
};

// The inner approximation S_v of the yaw-independent feasible set V*.
struct FlatInputSet {
  int s1 = 5;  // angles linspace(0, 2 pi, s1), endpoint repeating 0
  int s2 = 2;  // cap radii linspace(0, r_max, s2)
  Eigen::Matrix<double, Eigen::Dynamic, kInputDim> vertices;  // one per row
  Polytope facets;  // unit-normalised rows, one per (merged) facet
};

enum class TerminalCost { kNone, kRiccati };

struct MpcSetup {
  int Np = 3;  // prediction horizon
  Eigen::Matrix<double, kStateDim, kStateDim> Q =
      Eigen::Matrix<double, kStateDim, kStateDim>::Identity();  // state weight (symmetric PD)
  Eigen::Matrix<double, kInputDim, kInputDim> R =
      Eigen::Matrix<double, kInputDim, kInputDim>::Identity();  // flat-input weight (symmetric PD)
  Polytope X;  // state constraints on x_1..x_Np; x_0 in X is the parameter domain
  TerminalCost terminal_cost = TerminalCost::kNone;
  // Terminal weight P on x_Np: zero unless terminal_cost is kRiccati, then the
  // solution of the discrete algebraic Riccati equation for (A, B, Q, R).
  Eigen::Matrix<double, kStateDim, kStateDim> P =
      Eigen::Matrix<double, kStateDim, kStateDim>::Zero();
  Polytope terminal_set;  // extra rows on x_Np; zero rows when off
};

struct Problem {
  std::string name;  // free text, e.g. "paper"
  Model model;
  FlatInputSet sv;
  MpcSetup mpc;
};

// Discrete matrices of the linearised model x+ = A x + B v.
Eigen::Matrix<double, kStateDim, kStateDim> state_matrix(const Model& model);
Eigen::Matrix<double, kStateDim, kInputDim> input_matrix(const Model& model);

// The box {lower <= y <= upper} as 2n unit rows: [I; -I] y <= [upper; -lower].
Polytope box_polytope(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);

// Solution P of the discrete algebraic Riccati equation
//   P = Q + A'PA - A'PB (R + B'PB)^{-1} B'PA.
// Fails if the iteration does not converge (e.g. (A, B) not stabilisable).
Result<Eigen::MatrixXd> solve_dare(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                   const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R);

}  // namespace flatmpc::index
