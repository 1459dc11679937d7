// The JSON wire format of control queries and answers (SPEC section 4), shared
// by `flatmpc eval`, the HTTP server and the clients so that they cannot drift
// apart. Units are SI (m, m/s, m/s^2, rad).
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "flatmpc/index/control.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::api {

// Error codes of the {"error": {"code": ..., "message": ...}} object.
inline constexpr const char* kBadRequest = "bad_request";
inline constexpr const char* kOutsideFeasibleSet = "outside_feasible_set";
inline constexpr const char* kSolverFailure = "solver_failure";
inline constexpr const char* kPayloadTooLarge = "payload_too_large";
inline constexpr const char* kNotFound = "not_found";
inline constexpr const char* kBusy = "busy";  // 503: the request's work exceeded its bound

struct ControlQuery {
  index::StateVector x = index::StateVector::Zero();
  double psi = 0.0;
  index::LookupMode mode = index::LookupMode::kStrict;
  std::optional<int> hint;  // region id to start a walk from
  // Who asks (the ground-station page lists vehicles by it): 1 to 64
  // printable ASCII characters.
  std::optional<std::string> vehicle;
};

// {"x": [6 numbers], "psi": number, "mode": "strict"|"nearest", "hint": int,
//  "vehicle": "name"};
// only "x" is required. Fails with a message naming the field.
// Request bodies nested deeper than this are refused before parsing (a
// control query nests 2 deep, a batch 4).
inline constexpr int kMaxBodyDepth = 8;

index::Result<ControlQuery> parse_control_query(const nlohmann::json& body);
index::Result<ControlQuery> parse_control_query(const std::string& text);

// The body of POST /v1/control/batch, {"queries": [query, ...]}: one parsed
// query (or its error) per item. Fails with kInvalidArgument when the body is
// not such an object, and with kUnsupported when it holds more than
// max_queries items (the server answers 413).
index::Result<std::vector<index::Result<ControlQuery>>> parse_batch_queries(
    const std::string& text, std::size_t max_queries);

// {"region", "v", "u": {"thrust", "roll", "pitch"}, "cost", "sequence", "fallback"}.
nlohmann::ordered_json control_to_json(const index::Control& control);

// The inverse of control_to_json (what a client reads); fails with a message
// when a field is missing or of the wrong type.
index::Result<index::Control> control_from_json(const nlohmann::json& body);

// The body a client sends for q (the inverse of parse_control_query).
nlohmann::ordered_json query_to_json(const ControlQuery& q);

nlohmann::ordered_json error_to_json(const std::string& code, const std::string& message);

// The answer to one query as HTTP would give it: the control, or the error
// object for an outside state or a solver failure.
nlohmann::ordered_json answer_to_json(index::EvalStatus status, const index::Control& control);

// A request body as JSON, refused as every body is: a NUL byte, nesting past
// kMaxBodyDepth, a key twice in an object, malformed JSON.
index::Result<nlohmann::json> parse_json_body(const std::string& text);

// The queries and answers of the problem kinds of SPEC section 13.
// {"theta": [num_parameters numbers]}: fails with a message naming the field.
index::Result<index::ParamVector> parse_solve_query(const nlohmann::json& body, int num_parameters);
index::Result<index::ParamVector> parse_solve_query(const std::string& text, int num_parameters);
// {"region": r, "z": [...], "cost": J}.
nlohmann::ordered_json solution_to_json(const index::SolutionAnswer& answer);
// The answer, or the error object for an infeasible parameter.
nlohmann::ordered_json solve_answer_to_json(index::EvalStatus status,
                                            const index::SolutionAnswer& answer);

}  // namespace flatmpc::api
