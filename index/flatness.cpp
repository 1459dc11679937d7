#include "flatmpc/index/flatness.hpp"

#include <algorithm>
#include <cmath>

namespace flatmpc::index {

Attitude phi_psi(const InputVector& v, double psi, double g) {
  const double w3 = v(2) + g;
  Attitude u;
  u.thrust = std::sqrt(v(0) * v(0) + v(1) * v(1) + w3 * w3);
  if (u.thrust == 0.0) return u;
  const double s = std::sin(psi), c = std::cos(psi);
  // Clamp guards asin against |argument| exceeding 1 by round-off.
  const double a = std::clamp((v(0) * s - v(1) * c) / u.thrust, -1.0, 1.0);
  u.roll = std::asin(a);
  u.pitch = std::atan((v(0) * c + v(1) * s) / w3);
  return u;
}

InputVector h_psi(const Attitude& u, double psi, double g) {
  const double s = std::sin(psi), c = std::cos(psi);
  const double cphi = std::cos(u.roll), sphi = std::sin(u.roll);
  const double cth = std::cos(u.pitch), sth = std::sin(u.pitch);
  InputVector v;
  v << u.thrust * (cphi * sth * c + sphi * s), u.thrust * (cphi * sth * s - sphi * c),
      -g + u.thrust * cphi * cth;
  return v;
}

bool in_input_set(const Attitude& u, const Model& model, double tol) {
  return u.thrust >= -tol && u.thrust <= model.Tmax + tol &&
         std::abs(u.roll) <= model.eps_max + tol && std::abs(u.pitch) <= model.eps_max + tol;
}

Attitude applied_input(const InputVector& v, double psi, const Model& model) {
  Attitude u = phi_psi(v, psi, model.g);
  u.thrust = std::clamp(u.thrust, 0.0, model.Tmax);
  u.roll = std::clamp(u.roll, -model.eps_max, model.eps_max);
  u.pitch = std::clamp(u.pitch, -model.eps_max, model.eps_max);
  return u;
}

bool in_yaw_free_set(const InputVector& v, const Model& model, double rel_tol) {
  const double w1 = v(0), w2 = v(1), w3 = v(2) + model.g;
  const double r = std::hypot(w1, w2);
  const double slack = rel_tol * model.Tmax;
  return r <= std::tan(model.eps_max) * w3 + slack &&
         std::sqrt(w1 * w1 + w2 * w2 + w3 * w3) <= model.Tmax + slack;
}

}  // namespace flatmpc::index
