// Small helpers shared by the subcommands: parsing comma-separated vectors,
// and the one-line error convention (`flatmpc <cmd>: <message>`).
#pragma once

#include <optional>
#include <string>

#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/problem.hpp"

namespace flatmpc::app {

// Exit codes of the flatmpc binary.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;  // the command ran and found a failure
inline constexpr int kExitUsage = 2;    // bad arguments or a command not built yet

// Parses "x,y,z,vx,vy,vz" (6 finite numbers); nullopt with a message otherwise.
std::optional<index::StateVector> parse_state(const std::string& text, std::string* error);
// Parses "t1,t2,..." (n finite numbers, a problem's parameter).
std::optional<index::ParamVector> parse_parameter(const std::string& text, int n,
                                                  std::string* error);

// Prints "flatmpc <command>: <message>" on stderr and returns code.
int fail(const std::string& command, const std::string& message, int code = kExitFailure);

}  // namespace flatmpc::app
