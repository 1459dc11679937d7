// The vehicle's closed loop (`flatmpc sim`): the discretised translational
// model (1) of the paper, x+ = A x + B h_psi(u), driven by u = phi_psi(v) with
// v from a control source (the embedded store with the walk locator and the
// previous region as hint, the online QP, or a server), with an optional yaw
// rate, acceleration disturbance and measurement noise (seeded, so a run is
// reproducible).
#pragma once

#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "flatmpc/client/mission.hpp"
#include "flatmpc/index/control.hpp"
#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::client {

struct SimOptions {
  index::StateVector x0 = index::StateVector::Zero();
  int steps = 400;
  double psi0 = 0.0;             // rad
  double yaw_rate = 0.0;         // rad/s
  double disturbance_std = 0.0;  // m/s^2, added to the acceleration each step
  double noise_std = 0.0;        // m and m/s, added to the measured state
  unsigned long long seed = 1;
  // A mission (mission.hpp): the law is evaluated at the error state to the
  // current waypoint; none: hover at the origin.
  std::vector<Waypoint> waypoints;
  double reach = 0.05;  // m

  // The one check of a flight's options, for every front (flatmpc sim,
  // Python's flatmpc.simulate): steps in [1, kMaxSteps], x0, psi0 and the
  // yaw rate finite, the disturbance and the noise finite and >= 0, reach a
  // positive distance. The message names the field as the user wrote it.
  static constexpr int kMaxSteps = 100'000'000;
  index::Status is_valid() const;
};

struct SimStep {
  int step = 0;
  double t = 0.0;
  index::StateVector x;  // true state at the step
  double psi = 0.0;
  index::Control control;  // the applied control (hover when !answered)
  bool answered = true;    // false: the source had no control here; hover applied
  double lookup_ns = 0.0;  // the source's time for this step
  Eigen::Vector3d ref = Eigen::Vector3d::Zero();  // the hover position flown to, m
};

// The control at a measured state; hint is the previous answer's region (-1
// none). nullopt: no control at this state (outside the feasible set in
// strict mode); an error: the source itself failed (a server gone).
// lookup_ns receives the time the source spent.
using SourceAnswer = index::Result<std::optional<index::Control>>;
using ControlSource = std::function<SourceAnswer(const index::StateVector& x, double psi, int hint,
                                                 double* lookup_ns)>;

// Runs the closed loop. On a source error it stops, leaves the steps flown so
// far in *out and returns the error. reached (optional) receives the
// mission's reach steps (SimSummary::reached_step).
index::Status simulate(const index::Model& model, const SimOptions& options,
                       const ControlSource& source, std::vector<SimStep>* out,
                       std::vector<int>* reached = nullptr);

// x+ = A x + B (h_psi(u) + w): one step of model (1); w is an acceleration.
index::StateVector step_model(const index::Model& model, const index::StateVector& x,
                              const index::Attitude& u, double psi,
                              const index::InputVector& w = index::InputVector::Zero());

// What a run did, for people and scripts.
struct SimSummary {
  int steps = 0;
  index::StateVector final_x = index::StateVector::Zero();
  double final_error = 0.0;  // max |x_i| at the last step (distance to hover)
  int settled_step = -1;     // first step after which max |x_i| <= tolerance stays; -1 never
  int unanswered = 0;        // steps flown on hover for want of a control
  int outside_u = 0;         // applied inputs outside U by more than 1e-9 (must be 0)
  int regions_visited = 0;   // distinct region ids (online QP: 0)
  double thrust_min = 0.0, thrust_max = 0.0, max_abs_roll = 0.0, max_abs_pitch = 0.0;
  double lookup_p50_ns = 0.0, lookup_p99_ns = 0.0, lookup_max_ns = 0.0;
  // With waypoints: per waypoint, the step its completed stay within reach
  // began (-1: not reached). final_error and settled_step are then taken to
  // each step's reference.
  std::vector<int> reached_step;
};
SimSummary summarize(const index::Model& model, const std::vector<SimStep>& steps,
                     double settle_tolerance = 0.05, std::vector<int> reached_step = {});

// The CSV of SPEC section 3: a header line, then one line per step with
// step,t,x,y,z,vx,vy,vz,psi,region,v1,v2,v3,thrust,roll,pitch,lookup_ns (SI
// units, angles in radians, 17 significant digits); with_ref appends
// ref_x,ref_y,ref_z (a mission's reference).
void write_csv(std::ostream& out, const std::vector<SimStep>& steps, bool with_ref = false);

}  // namespace flatmpc::client
