// The problem configuration file (JSON, SI units), e.g. data/paper.json:
//
//   {"name": "paper",
//    "model": {"Ts": 0.1, "g": 9.81, "Tmax": 14.2245, "eps_max": 0.1745},
//    "flat_input_set": {"s1": 5, "s2": 2},
//    "mpc": {"Np": 3,
//            "Q": [50, 50, 50, 5, 5, 5],          // diagonal, or a 6x6 matrix
//            "R": [5, 5, 5],                      // diagonal, or a 3x3 matrix
//            "X": {"lower": [6 numbers], "upper": [6 numbers]},
//            "terminal_cost": "none" | "riccati",
//            "terminal_set": null | {"lower": [6], "upper": [6]} | {"H": [[6],..], "h": [..]}}}
//
// Loading validates every field and builds S_v (CGAL), refusing a
// configuration whose S_v leaves V*. Errors are one line naming the field.
#pragma once

#include <string>

#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::partition {

index::Result<index::Problem> load_config(const std::string& path);
index::Result<index::Problem> parse_config(const std::string& json_text);

}  // namespace flatmpc::partition
