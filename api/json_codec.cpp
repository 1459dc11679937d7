#include "flatmpc/api/json_codec.hpp"

#include <cmath>
#include <limits>
#include <unordered_set>

namespace flatmpc::api {
namespace {

index::Error bad(const std::string& message) {
  return index::make_error(index::ErrorCode::kInvalidArgument, message);
}

// Whether the brackets of text nest at most max_depth deep (outside
// strings), by one pass over the bytes: a body of 4 MB of '[' once cost a
// connection thread 0.5-0.9 s and 300 MB in the parser (issue 29). A
// control query nests 2 deep, a batch 4.
bool nesting_within(const std::string& text, int max_depth) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) return false;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return true;
}

// A request body as JSON. nlohmann stops at a NUL and ignores what follows,
// so such a body is refused; so is one nested deeper than any query, and
// one with a key twice in an object (nlohmann keeps the last, so
// "x":[in],"x":[out] meant one thing to a front or a log and another here).
index::Result<nlohmann::json> parse_body(const std::string& text, const char* malformed) {
  if (text.find('\0') != std::string::npos) return bad("a NUL byte in the body");
  if (!nesting_within(text, kMaxBodyDepth))
    return bad("JSON nested deeper than " + std::to_string(kMaxBodyDepth) + " levels");
  std::vector<std::unordered_set<std::string>> keys;  // per open object, its keys so far
  std::string duplicate;
  const nlohmann::json::parser_callback_t note_keys = [&](int, nlohmann::json::parse_event_t event,
                                                          nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (event == E::object_start) {
      keys.emplace_back();
    } else if (event == E::object_end) {
      if (!keys.empty()) keys.pop_back();
    } else if (event == E::key && !keys.empty() && duplicate.empty()) {
      const std::string& key = parsed.get_ref<const std::string&>();
      if (!keys.back().insert(key).second) duplicate = key.substr(0, 40);
    }
    return true;
  };
  nlohmann::json body = nlohmann::json::parse(text, note_keys, /*allow_exceptions=*/false);
  if (body.is_discarded()) return bad(malformed);
  if (!duplicate.empty()) return bad("the key \"" + duplicate + "\" appears twice in one object");
  return body;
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
  if (body.contains("vehicle") && !body.at("vehicle").is_null()) {
    const nlohmann::json& v = body.at("vehicle");
    if (!v.is_string()) return bad("\"vehicle\" must be a name (a string)");
    const std::string& name = v.get_ref<const std::string&>();
    const bool printable =
        std::all_of(name.begin(), name.end(), [](char ch) { return ch >= 0x20 && ch < 0x7f; });
    if (name.empty() || name.size() > 64 || !printable)
      return bad("\"vehicle\" must be 1 to 64 printable ASCII characters");
    q.vehicle = name;
  }
  return q;
}

index::Result<ControlQuery> parse_control_query(const std::string& text) {
  auto body = parse_body(text, "malformed JSON");
  if (!body) return body.error();
  return parse_control_query(body.value());
}

index::Result<std::vector<index::Result<ControlQuery>>> parse_batch_queries(
    const std::string& text, std::size_t max_queries) {
  auto parsed = parse_body(text, "body is not JSON");
  if (!parsed) return parsed.error();
  const nlohmann::json& body = parsed.value();
  if (!body.is_object() || !body.contains("queries") || !body["queries"].is_array()) {
    return bad("queries: must be an array of queries");
  }
  const auto& queries = body["queries"];
  if (queries.size() > max_queries) {
    return index::make_error(index::ErrorCode::kUnsupported,
                             "queries: at most " + std::to_string(max_queries) +
                                 " a request, got " + std::to_string(queries.size()));
  }
  std::vector<index::Result<ControlQuery>> out;
  out.reserve(queries.size());
  for (const auto& item : queries) out.push_back(parse_control_query(item));
  return out;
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

namespace {

index::Result<index::Control> control_from_json_checked(const nlohmann::json& b);

}  // namespace

// A lying or broken server must not crash the vehicle: every field is
// type-checked, and anything nlohmann would still throw on is an error.
index::Result<index::Control> control_from_json(const nlohmann::json& b) {
  try {
    return control_from_json_checked(b);
  } catch (const nlohmann::json::exception& e) {
    return index::make_error(index::ErrorCode::kCorrupt,
                             std::string("malformed control answer: ") + e.what());
  }
}

namespace {

index::Result<index::Control> control_from_json_checked(const nlohmann::json& b) {
  auto number = [](const nlohmann::json& j) { return j.is_number(); };
  auto triple = [&](const nlohmann::json& j) {
    return j.is_array() && j.size() == 3 && number(j[0]) && number(j[1]) && number(j[2]);
  };
  if (!b.is_object() || !b.contains("region") || !b["region"].is_number_integer() ||
      !b.contains("v") || !triple(b["v"]) || !b.contains("u") || !b["u"].is_object() ||
      !b["u"].contains("thrust") || !number(b["u"]["thrust"]) || !b["u"].contains("roll") ||
      !number(b["u"]["roll"]) || !b["u"].contains("pitch") || !number(b["u"]["pitch"]) ||
      !b.contains("cost") || !number(b["cost"])) {
    return index::make_error(index::ErrorCode::kCorrupt,
                             "not a control answer (region, v, u, cost expected)");
  }
  // Read as its own kind: 18446744073709551615 taken as a signed number is
  // -1, which once passed for a region id.
  const auto& region = b["region"];
  const bool in_range = region.is_number_unsigned()
                            ? region.get<unsigned long long>() <=
                                  static_cast<unsigned long long>(std::numeric_limits<int>::max())
                            : region.get<long long>() >= -1 &&
                                  region.get<long long>() <= std::numeric_limits<int>::max();
  if (!in_range) return index::make_error(index::ErrorCode::kCorrupt, "region id out of range");
  index::Control c;
  c.region = region.get<int>();
  for (int i = 0; i < index::kInputDim; ++i) c.v(i) = b["v"][i].get<double>();
  c.u.thrust = b["u"]["thrust"].get<double>();
  c.u.roll = b["u"]["roll"].get<double>();
  c.u.pitch = b["u"]["pitch"].get<double>();
  c.cost = b["cost"].get<double>();
  if (!c.v.allFinite() || !std::isfinite(c.u.thrust) || !std::isfinite(c.u.roll) ||
      !std::isfinite(c.u.pitch) || !std::isfinite(c.cost))
    return index::make_error(index::ErrorCode::kCorrupt,
                             "a control answer with a non-finite number");
  if (b.contains("fallback") && !b["fallback"].is_boolean())
    return index::make_error(index::ErrorCode::kCorrupt, "\"fallback\" is not a boolean");
  c.fallback = b.contains("fallback") && b["fallback"].get<bool>();
  if (b.contains("sequence") && b["sequence"].is_array()) {
    const auto& seq = b["sequence"];
    c.sequence.resize(static_cast<Eigen::Index>(seq.size() * index::kInputDim));
    for (size_t k = 0; k < seq.size(); ++k) {
      if (!triple(seq[k])) return index::make_error(index::ErrorCode::kCorrupt, "bad sequence");
      for (int i = 0; i < index::kInputDim; ++i)
        c.sequence(static_cast<Eigen::Index>(k * index::kInputDim + i)) = seq[k][i].get<double>();
    }
  }
  return c;
}

}  // namespace

nlohmann::ordered_json query_to_json(const ControlQuery& q) {
  nlohmann::ordered_json j = {
      {"x", {q.x(0), q.x(1), q.x(2), q.x(3), q.x(4), q.x(5)}},
      {"psi", q.psi},
      {"mode", q.mode == index::LookupMode::kNearest ? "nearest" : "strict"}};
  if (q.hint) j["hint"] = *q.hint;
  if (q.vehicle) j["vehicle"] = *q.vehicle;
  return j;
}

nlohmann::ordered_json error_to_json(const std::string& code, const std::string& message) {
  return {{"error", {{"code", code}, {"message", message}}}};
}

index::Result<index::ParamVector> parse_solve_query(const nlohmann::json& body,
                                                    int num_parameters) {
  if (!body.is_object()) return bad("the query must be a JSON object {\"theta\": [...]}");
  if (!body.contains("theta")) return bad("theta: missing");
  for (const auto& item : body.items()) {
    if (item.key() != "theta") return bad(item.key().substr(0, 40) + ": unknown field");
  }
  const nlohmann::json& t = body["theta"];
  if (!t.is_array() || static_cast<int>(t.size()) != num_parameters) {
    return bad("theta: must be an array of " + std::to_string(num_parameters) + " numbers");
  }
  index::ParamVector theta(num_parameters);
  for (int i = 0; i < num_parameters; ++i) {
    if (!t[i].is_number()) return bad("theta[" + std::to_string(i) + "]: must be a number");
    theta(i) = t[i].get<double>();
    if (!std::isfinite(theta(i))) return bad("theta[" + std::to_string(i) + "]: must be finite");
  }
  return theta;
}

index::Result<nlohmann::json> parse_json_body(const std::string& text) {
  return parse_body(text, "malformed JSON");
}

index::Result<index::ParamVector> parse_solve_query(const std::string& text, int num_parameters) {
  auto body = parse_body(text, "malformed JSON");
  if (!body) return body.error();
  return parse_solve_query(body.value(), num_parameters);
}

nlohmann::ordered_json solution_to_json(const index::SolutionAnswer& answer) {
  nlohmann::ordered_json z = nlohmann::ordered_json::array();
  for (Eigen::Index i = 0; i < answer.z.size(); ++i) z.push_back(answer.z(i));
  return {{"region", answer.region}, {"z", std::move(z)}, {"cost", answer.cost}};
}

nlohmann::ordered_json solve_answer_to_json(index::EvalStatus status,
                                            const index::SolutionAnswer& answer) {
  switch (status) {
    case index::EvalStatus::kOk:
      return solution_to_json(answer);
    case index::EvalStatus::kOutsideFeasibleSet:
      return error_to_json(kOutsideFeasibleSet,
                           "the parameter is outside the feasible set of the problem");
    case index::EvalStatus::kInvalidInput:
      return error_to_json(kBadRequest, "the parameter must be finite, of the problem's size");
    case index::EvalStatus::kFailed:
      break;
  }
  return error_to_json(kSolverFailure, "the online solver did not converge");
}

nlohmann::ordered_json answer_to_json(index::EvalStatus status, const index::Control& control) {
  switch (status) {
    case index::EvalStatus::kOk:
      return control_to_json(control);
    case index::EvalStatus::kOutsideFeasibleSet:
      return error_to_json(kOutsideFeasibleSet,
                           "the state is outside the feasible set of the MPC (strict mode)");
    case index::EvalStatus::kInvalidInput:
      return error_to_json(kBadRequest, "the state and the yaw must be finite");
    case index::EvalStatus::kFailed:
      break;
  }
  return error_to_json(kSolverFailure, "the online solver did not converge");
}

}  // namespace flatmpc::api
