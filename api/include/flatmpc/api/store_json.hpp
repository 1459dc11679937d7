// The description of a loaded store: the body of GET /v1/store and of
// `flatmpc info --json` (SPEC sections 3 and 4).
#pragma once

#include <nlohmann/json.hpp>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/explicit_solution.hpp"

namespace flatmpc::api {

nlohmann::ordered_json store_to_json(const index::ExplicitMpc& mpc);
// A store of kind mpqp or lti: {"kind", "regions", "dimensions": {"parameters",
// "decisions", "constraints", "outputs"}, "problem": its source data,
// "store_bytes", "format_version", "checksum"}.
nlohmann::ordered_json store_to_json(const index::ExplicitSolution& solution);

// Region id's half-spaces, first-move law and neighbours (GET /v1/regions/{id}).
// Precondition: 0 <= id < regions().size().
nlohmann::ordered_json region_to_json(const index::ExplicitMpc& mpc, int id);

}  // namespace flatmpc::api
