#include "flatmpc/client/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <random>
#include <set>

#include "flatmpc/index/flatness.hpp"

namespace flatmpc::client {
namespace {

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(values.size()))) - 1;
  const auto at = values.begin() + static_cast<std::ptrdiff_t>(std::min(k, values.size() - 1));
  std::nth_element(values.begin(), at, values.end());
  return *at;
}

}  // namespace

index::StateVector step_model(const index::Model& model, const index::StateVector& x,
                              const index::Attitude& u, double psi, const index::InputVector& w) {
  const auto A = index::state_matrix(model);
  const auto B = index::input_matrix(model);
  return A * x + B * (index::h_psi(u, psi, model.g) + w);
}

index::Status SimOptions::is_valid() const {
  auto bad = [](const std::string& m) {
    return index::make_error(index::ErrorCode::kInvalidArgument, m);
  };
  if (steps < 1 || steps > kMaxSteps)
    return bad("steps must be between 1 and " + std::to_string(kMaxSteps));
  if (!x0.allFinite()) return bad("x0 must be finite");
  for (auto [name, v] : {std::pair{"psi0", psi0}, {"yaw rate", yaw_rate}})
    if (!std::isfinite(v)) return bad(std::string(name) + " must be finite");
  for (auto [name, v] : {std::pair{"disturbance", disturbance_std}, {"noise", noise_std}})
    if (!std::isfinite(v) || v < 0) return bad(std::string(name) + " must be a finite number >= 0");
  if (!std::isfinite(reach) || !(reach > 0)) return bad("reach must be a positive distance (m)");
  return index::Ok{};
}

index::Status simulate(const index::Model& model, const SimOptions& o, const ControlSource& source,
                       std::vector<SimStep>* out, std::vector<int>* reached) {
  MissionTracker mission(o.waypoints, o.reach, model.Ts);
  out->clear();
  out->reserve(static_cast<std::size_t>(std::max(o.steps, 0)));
  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  index::StateVector x = o.x0;
  int hint = -1;
  for (int k = 0; k < o.steps; ++k) {
    SimStep s;
    s.step = k;
    s.t = k * model.Ts;
    s.x = x;
    s.psi = o.psi0 + o.yaw_rate * s.t;
    index::StateVector measured = x;
    if (o.noise_std > 0)
      for (int i = 0; i < index::kStateDim; ++i) measured(i) += o.noise_std * normal(rng);
    // A mission flies to its reference: the law at the error state.
    s.ref = mission.update(k, measured.head<3>());
    measured.head<3>() -= s.ref;
    SourceAnswer answer = source(measured, s.psi, hint, &s.lookup_ns);
    if (!answer) {
      if (reached) *reached = mission.reached_step();
      return answer.error();
    }
    if (answer.value()) {
      s.control = std::move(*answer.value());
      hint = s.control.region;
    } else {
      s.answered = false;
      s.control.u = index::Attitude{model.g, 0.0, 0.0};  // hover: v = 0
      hint = -1;
    }
    index::InputVector w = index::InputVector::Zero();
    if (o.disturbance_std > 0)
      for (int i = 0; i < index::kInputDim; ++i) w(i) = o.disturbance_std * normal(rng);
    out->push_back(s);
    x = step_model(model, x, s.control.u, s.psi, w);
  }
  if (reached) *reached = mission.reached_step();
  return index::Ok{};
}

SimSummary summarize(const index::Model& model, const std::vector<SimStep>& steps,
                     double settle_tolerance, std::vector<int> reached_step) {
  SimSummary s;
  s.reached_step = std::move(reached_step);
  // The error to each step's reference (the origin without a mission).
  const auto error = [](const SimStep& st) {
    index::StateVector e = st.x;
    e.head<3>() -= st.ref;
    return e.cwiseAbs().maxCoeff();
  };
  s.steps = static_cast<int>(steps.size());
  if (steps.empty()) return s;
  std::set<int> regions;
  std::vector<double> lookups;
  lookups.reserve(steps.size());
  s.thrust_min = steps.front().control.u.thrust;
  s.thrust_max = s.thrust_min;
  for (const SimStep& st : steps) {
    const index::Attitude& u = st.control.u;
    s.unanswered += !st.answered;
    s.outside_u += !index::in_input_set(u, model, 1e-9);
    if (st.control.region >= 0) regions.insert(st.control.region);
    s.thrust_min = std::min(s.thrust_min, u.thrust);
    s.thrust_max = std::max(s.thrust_max, u.thrust);
    s.max_abs_roll = std::max(s.max_abs_roll, std::abs(u.roll));
    s.max_abs_pitch = std::max(s.max_abs_pitch, std::abs(u.pitch));
    lookups.push_back(st.lookup_ns);
  }
  s.regions_visited = static_cast<int>(regions.size());
  s.final_x = steps.back().x;
  s.final_error = error(steps.back());
  for (int k = s.steps - 1; k >= 0 && error(steps[k]) <= settle_tolerance; --k) s.settled_step = k;
  s.lookup_p50_ns = percentile(lookups, 0.50);
  s.lookup_p99_ns = percentile(lookups, 0.99);
  s.lookup_max_ns = *std::max_element(lookups.begin(), lookups.end());
  return s;
}

void write_csv(std::ostream& out, const std::vector<SimStep>& steps, bool with_ref) {
  out << "step,t,x,y,z,vx,vy,vz,psi,region,v1,v2,v3,thrust,roll,pitch,lookup_ns"
      << (with_ref ? ",ref_x,ref_y,ref_z\n" : "\n");
  char buf[64];
  const auto num = [&](double d) {
    std::snprintf(buf, sizeof buf, "%.17g", d);
    out << ',' << buf;
  };
  for (const SimStep& s : steps) {
    out << s.step;
    num(s.t);
    for (int i = 0; i < index::kStateDim; ++i) num(s.x(i));
    num(s.psi);
    out << ',' << s.control.region;
    for (int i = 0; i < index::kInputDim; ++i) num(s.control.v(i));
    num(s.control.u.thrust);
    num(s.control.u.roll);
    num(s.control.u.pitch);
    std::snprintf(buf, sizeof buf, "%.0f", s.lookup_ns);
    out << ',' << buf;
    if (with_ref)
      for (int i = 0; i < 3; ++i) num(s.ref(i));
    out << '\n';
  }
}

}  // namespace flatmpc::client
