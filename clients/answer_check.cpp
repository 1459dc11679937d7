#include "flatmpc/client/answer_check.hpp"

#include <cmath>

#include "flatmpc/index/flatness.hpp"

namespace flatmpc::client {
namespace {

index::Status corrupt(const std::string& what) {
  return index::make_error(index::ErrorCode::kCorrupt, "an answer with " + what);
}

}  // namespace

index::Status check_answer(const index::Control& c) {
  if (!c.v.allFinite()) return corrupt("a non-finite v");
  if (!std::isfinite(c.u.thrust) || !std::isfinite(c.u.roll) || !std::isfinite(c.u.pitch))
    return corrupt("a non-finite thrust, roll or pitch");
  if (!std::isfinite(c.cost)) return corrupt("a non-finite cost");
  if (c.region < 0) return corrupt("no region (" + std::to_string(c.region) + ")");
  return index::Ok{};
}

index::Status check_answer(const index::Control& c, const index::Model& model, double psi,
                           int regions) {
  if (auto s = check_answer(c); !s) return s;
  const double tol = kAnswerTolerance;
  if (regions > 0 && c.region >= regions)
    return corrupt("region " + std::to_string(c.region) + " of a store of " +
                   std::to_string(regions));
  if (c.v.cwiseAbs().maxCoeff() > model.Tmax + model.g)
    return corrupt("a flat input beyond any thrust (|v| > Tmax + g)");
  if (c.u.thrust < -tol * model.Tmax || c.u.thrust > model.Tmax * (1 + tol))
    return corrupt("a thrust outside [0, Tmax]");
  if (std::abs(c.u.roll) > model.eps_max * (1 + tol) ||
      std::abs(c.u.pitch) > model.eps_max * (1 + tol))
    return corrupt("a roll or pitch beyond eps_max");
  const index::Attitude u = index::applied_input(c.v, psi, model);
  if (std::abs(u.thrust - c.u.thrust) > tol * model.Tmax || std::abs(u.roll - c.u.roll) > tol ||
      std::abs(u.pitch - c.u.pitch) > tol)
    return corrupt("u that is not phi_psi(v)");
  return index::Ok{};
}

}  // namespace flatmpc::client
