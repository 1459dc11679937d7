// The answer to a control query: which region (if any) the state is in, the
// optimal flat input and plan, the physical input, and the optimal cost.
#pragma once

#include <Eigen/Core>

#include "flatmpc/index/flatness.hpp"
#include "flatmpc/index/problem.hpp"

namespace flatmpc::index {

// A state is inside a region (or the parameter domain) when it violates none
// of its unit-normalised half-spaces by more than this (SPEC section 2).
inline constexpr double kBoundaryTolerance = 1e-7;

enum class LookupMode {
  kStrict,   // outside the feasible set is an answer of its own
  kNearest,  // outside, answer with the nearest law clipped into S_v (fallback)
};

enum class EvalStatus {
  kOk,
  kOutsideFeasibleSet,  // strict mode, and no region / the QP is infeasible
  kFailed,              // the online solver hit its iteration limit
  kInvalidInput,        // x or psi is not finite: nothing was evaluated
};

// What an answer holds besides region, v, u and cost.
enum class Detail {
  kFirstMove,  // Control::sequence left empty (what a vehicle applies: TCP, sim)
  kPlan,       // also the whole plan z* in Control::sequence (HTTP, eval)
};

struct Control {
  int region = -1;                      // critical region id; -1 when solved online
  InputVector v = InputVector::Zero();  // first flat input v*_0, m/s^2
  Attitude u;                           // phi_psi(v*_0, psi)
  double cost = 0.0;                    // J*(x), the MPC objective
  // z* = [v_0; ...; v_{Np-1}], m/s^2: with Detail::kPlan (the online
  // solver always fills it), else empty.
  Eigen::VectorXd sequence;
  bool fallback = false;  // true when nearest mode answered outside the set
};

}  // namespace flatmpc::index
