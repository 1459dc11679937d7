// Shared fixtures for the test suite: the paper's problem and seeded sampling.
#pragma once

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "flatmpc/index/problem.hpp"
#include "flatmpc/partition/config.hpp"

namespace flatmpc::testing {

inline std::string data_path(const std::string& name) {
  return std::string(FLATMPC_DATA_DIR) + "/" + name;
}

// The problem of data/paper.json; aborts the test when it does not load.
inline const index::Problem& paper_problem() {
  static const index::Problem problem = [] {
    auto p = partition::load_config(data_path("paper.json"));
    if (!p) {
      ADD_FAILURE() << p.error().message;
      return index::Problem{};
    }
    return p.value();
  }();
  return problem;
}

// A state drawn uniformly from the box X of the paper's setup.
inline index::StateVector random_state_in_box(std::mt19937_64& rng, double scale = 1.0) {
  std::uniform_real_distribution<double> pos(-1.5 * scale, 1.5 * scale), vel(-scale, scale);
  index::StateVector x;
  x << pos(rng), pos(rng), pos(rng), vel(rng), vel(rng), vel(rng);
  return x;
}

}  // namespace flatmpc::testing
