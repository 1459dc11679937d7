// The vehicle's closed loop (issue #6, work in progress): the discretised
// translational model (1) of the paper, x+ = A x + B h_psi(u), driven by
// u = phi_psi(v) with v from a control source (the embedded store with the
// walk locator and the previous region as hint, or a server), with an
// optional yaw rate, acceleration disturbance and measurement noise (seeded).
#pragma once

#include <functional>
#include <vector>

#include "flatmpc/index/control.hpp"
#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::client {

struct SimOptions {
  index::StateVector x0 = index::StateVector::Zero();
  int steps = 400;
  double psi0 = 0.0;             // rad
  double yaw_rate = 0.0;         // rad/s
  double disturbance_std = 0.0;  // m/s^2, added to the acceleration
  double noise_std = 0.0;        // m and m/s, added to the measured state
  unsigned long long seed = 1;
};

struct SimStep {
  int step = 0;
  double t = 0.0;
  index::StateVector x;  // true state at the step
  double psi = 0.0;
  index::Control control;  // answer at the measured state (region -1: none)
  bool answered = true;    // false: no control (outside, or the source failed): hover
  double lookup_ns = 0.0;
};

// The control at a measured state; hint is the previous answer's region.
using ControlSource = std::function<index::Result<index::Control>(
    const index::StateVector& x, double psi, int hint, double* lookup_ns)>;

// Runs the closed loop; stops early only when the source returns an error
// marked kIo (a server gone), returning the steps so far in *out.
index::Status simulate(const index::Model& model, const SimOptions& options,
                       const ControlSource& source, std::vector<SimStep>* out);

// x+ = A x + B h_psi(u) + B w: one step of model (1).
index::StateVector step_model(const index::Model& model, const index::StateVector& x,
                              const index::Attitude& u, double psi,
                              const index::InputVector& w = index::InputVector::Zero());

}  // namespace flatmpc::client
