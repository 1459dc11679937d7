#include "flatmpc/client/simulator.hpp"

#include <random>

#include "flatmpc/index/flatness.hpp"

namespace flatmpc::client {

index::StateVector step_model(const index::Model& model, const index::StateVector& x,
                              const index::Attitude& u, double psi, const index::InputVector& w) {
  const auto A = index::state_matrix(model);
  const auto B = index::input_matrix(model);
  return A * x + B * (index::h_psi(u, psi, model.g) + w);
}

index::Status simulate(const index::Model& model, const SimOptions& o, const ControlSource& source,
                       std::vector<SimStep>* out) {
  out->clear();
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
    auto c = source(measured, s.psi, hint, &s.lookup_ns);
    if (!c && c.error().code == index::ErrorCode::kIo) return c.error();
    index::Attitude u{model.g, 0.0, 0.0};  // hover when there is no answer
    if (c) {
      s.control = c.value();
      u = s.control.u;
      hint = s.control.region;
    } else {
      s.answered = false;
      s.control.u = u;
      hint = -1;
    }
    index::InputVector w = index::InputVector::Zero();
    if (o.disturbance_std > 0)
      for (int i = 0; i < index::kInputDim; ++i) w(i) = o.disturbance_std * normal(rng);
    out->push_back(s);
    x = step_model(model, x, u, s.psi, w);
  }
  return index::Ok{};
}

}  // namespace flatmpc::client
