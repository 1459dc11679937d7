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
//
// The other problem kinds of SPEC section 13 (matrices as lists of rows, a
// number for a 1 x 1 one; vectors as lists):
//
//   {"name": "...", "problem": "mpqp",
//    "mpqp": {"H", "f", "F", "A", "b", "B", "thmin", "thmax"[, "Ath", "bth"][, "outputs": k]}}
//   {"name": "...", "problem": "lti",
//    "lti": {"A", "B", "Q", "R", "N", "xmin", "xmax", "umin", "umax"[, "P": matrix | "riccati"]
//            [, "terminal_set": {"H", "h"}]}}      // Q, R (and P): a matrix or its diagonal
#pragma once

#include <string>

#include "flatmpc/index/mpqp_problem.hpp"
#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::partition {

// The quadcopter's configuration (a config of another kind is refused).
index::Result<index::Problem> load_config(const std::string& path);
index::Result<index::Problem> parse_config(const std::string& json_text);

// A configuration of any kind: "problem" absent is the quadcopter.
struct ProblemConfig {
  index::ProblemKind kind = index::ProblemKind::kQuadcopter;
  index::Problem quadcopter;      // kQuadcopter
  index::GeneralProblem general;  // kMpqp, kLti
};
index::Result<ProblemConfig> load_problem_config(const std::string& path);
index::Result<ProblemConfig> parse_problem_config(const std::string& json_text);

}  // namespace flatmpc::partition
