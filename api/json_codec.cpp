#include "flatmpc/api/json_codec.hpp"

#include <cmath>

namespace flatmpc::api {
namespace {

index::Error bad(const std::string& message) {
  return index::make_error(index::ErrorCode::kInvalidArgument, message);
}

}  // namespace

index::Result<ControlQuery> parse_control_query(const nlohmann::json& body) {
  if (!body.is_object()) return bad("the query must be a JSON object");
  ControlQuery q;
  if (!body.contains("x")) return bad("\"x\" is missing");
  const nlohmann::json& x = body.at("x");
  if (!x.is_array() || x.size() != index::kStateDim) {
    return bad("\"x\" must be an array of 6 numbers [x, y, z, vx, vy, vz]");
  }
  for (int i = 0; i < index::kStateDim; ++i) {
    if (!x[i].is_number()) return bad("\"x\"[" + std::to_string(i) + "] must be a number");
    q.x(i) = x[i].get<double>();
    if (!std::isfinite(q.x(i))) return bad("\"x\"[" + std::to_string(i) + "] must be finite");
  }
  if (body.contains("psi") && !body.at("psi").is_null()) {
    const nlohmann::json& psi = body.at("psi");
    if (!psi.is_number()) return bad("\"psi\" must be a number (rad)");
    q.psi = psi.get<double>();
    if (!std::isfinite(q.psi)) return bad("\"psi\" must be finite");
  }
  if (body.contains("mode") && !body.at("mode").is_null()) {
    const nlohmann::json& mode = body.at("mode");
    if (mode == "strict") {
      q.mode = index::LookupMode::kStrict;
    } else if (mode == "nearest") {
      q.mode = index::LookupMode::kNearest;
    } else {
      return bad("\"mode\" must be \"strict\" or \"nearest\"");
    }
  }
  if (body.contains("hint") && !body.at("hint").is_null()) {
    const nlohmann::json& hint = body.at("hint");
    if (!hint.is_number_integer()) return bad("\"hint\" must be an integer region id");
    const auto h = hint.get<long long>();
    if (h < -1 || h > 1'000'000'000) return bad("\"hint\" is out of range");
    q.hint = static_cast<int>(h);
  }
  return q;
}

index::Result<ControlQuery> parse_control_query(const std::string& text) {
  nlohmann::json body = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (body.is_discarded()) return bad("malformed JSON");
  return parse_control_query(body);
}

nlohmann::ordered_json control_to_json(const index::Control& c) {
  nlohmann::ordered_json seq = nlohmann::ordered_json::array();
  for (Eigen::Index k = 0; k + 2 < c.sequence.size(); k += index::kInputDim) {
    seq.push_back({c.sequence(k), c.sequence(k + 1), c.sequence(k + 2)});
  }
  return {{"region", c.region},
          {"v", {c.v(0), c.v(1), c.v(2)}},
          {"u", {{"thrust", c.u.thrust}, {"roll", c.u.roll}, {"pitch", c.u.pitch}}},
          {"cost", c.cost},
          {"sequence", std::move(seq)},
          {"fallback", c.fallback}};
}

nlohmann::ordered_json error_to_json(const std::string& code, const std::string& message) {
  return {{"error", {{"code", code}, {"message", message}}}};
}

nlohmann::ordered_json answer_to_json(index::EvalStatus status, const index::Control& control) {
  switch (status) {
    case index::EvalStatus::kOk:
      return control_to_json(control);
    case index::EvalStatus::kOutsideFeasibleSet:
      return error_to_json(kOutsideFeasibleSet,
                           "the state is outside the feasible set of the MPC (strict mode)");
    case index::EvalStatus::kFailed:
      break;
  }
  return error_to_json(kSolverFailure, "the online solver did not converge");
}

}  // namespace flatmpc::api
