// A multi-parametric QP in the form every layer below the problem kinds uses
//
//   min_z  1/2 z'Hz + (f + F x)'z + x'Yx   s.t.  G z <= w + S x,   x in domain
//
// with any parameter dimension up to kMaxParameters (parameter.hpp). The
// quadcopter's MPC of SPEC section 1 is condensed into it here (f = 0); the
// other kinds of SPEC section 13 are in partition/problem_kinds.hpp.
//
// For the quadcopter:
// with decision z = [v_0; ...; v_{Np-1}] (flat inputs, m/s^2) and parameter
// x = x_0 (the measured state). The objective equals the MPC cost
// sum_{k<Np} x_k'Q x_k + v_k'R v_k (+ x_Np'P x_Np) exactly, so J*(x) is the
// paper's cost, constant term included. Rows of G follow the MPT3 conventions:
// v_k in S_v for k = 0..Np-1, then x_k in X for k = 1..Np, then the terminal
// set on x_Np when present.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "flatmpc/index/problem.hpp"

namespace flatmpc::index {

enum class RowKind { kInput, kState, kTerminal };

// Where a row of G comes from: which constraint set, which prediction step and
// which row of that set's H.
struct RowOrigin {
  RowKind kind = RowKind::kInput;
  int step = 0;  // k of v_k (inputs) or of x_k (states, terminal)
  int row = 0;   // row of S_v.H, X.H or terminal_set.H
};

struct CondensedMpqp {
  Eigen::MatrixXd H;              // nz x nz, symmetric positive definite
  Eigen::MatrixXd F;              // nz x nx
  Eigen::VectorXd f;              // nz, or empty for zero (the quadcopter's)
  Eigen::MatrixXd Y;              // nx x nx, symmetric positive semidefinite
  Eigen::MatrixXd G;              // m x nz
  Eigen::VectorXd w;              // m
  Eigen::MatrixXd S;              // m x nx
  Polytope domain;                // the parameter set X (x_0 in X)
  std::vector<RowOrigin> origin;  // one per row of G (the quadcopter's; empty for other kinds)

  int num_decisions() const { return static_cast<int>(H.rows()); }
  int num_parameters() const { return static_cast<int>(F.cols()); }
  int num_constraints() const { return static_cast<int>(G.rows()); }

  // The objective at (x, z), equal to the MPC cost of the rolled-out plan.
  // The linear term (f + F x)'z: what the online QP is given.
  Eigen::VectorXd linear_term(const Eigen::Ref<const Eigen::VectorXd>& x) const {
    if (f.size() == 0) return F * x;
    return f + F * x;
  }
  double cost(const Eigen::VectorXd& x, const Eigen::VectorXd& z) const;
};

// Condenses the problem. Preconditions: the Problem is valid (as
// partition::load_config() guarantees); the result then has H positive definite.
CondensedMpqp condense(const Problem& problem);

// The same problem with only the input rows (v_k in S_v): always feasible, it
// is the relaxation that `nearest` mode falls back to when the state
// constraints cannot be met.
CondensedMpqp input_rows_only(const CondensedMpqp& mpqp);

}  // namespace flatmpc::index
