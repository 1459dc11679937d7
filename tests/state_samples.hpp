// The locator test set: seeded states of a store, uniform in X, within 1e-6
// of region facets on either side, and along closed-loop trajectories (each
// with the previous step's region as its hint).
#pragma once

#include <random>
#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/problem.hpp"
#include "test_support.hpp"

namespace flatmpc::testing {

struct Sample {
  index::StateVector x;
  int hint = -1;
};

inline std::vector<Sample> samples(const index::ExplicitMpc& mpc, int uniform, int near_facet,
                                   int trajectories, int steps) {
  std::mt19937_64 rng(31);
  std::vector<Sample> out;
  for (int i = 0; i < uniform; ++i) out.push_back({random_state_in_box(rng), -1});
  const auto& regions = mpc.regions();
  std::uniform_int_distribution<int> pick(0, static_cast<int>(regions.size()) - 1);
  std::uniform_real_distribution<double> offset(-1e-6, 1e-6), unit(0.0, 1.0);
  for (int i = 0; i < near_facet; ++i) {
    const index::Region& r = regions[pick(rng)];
    const int f = std::uniform_int_distribution<int>(0, static_cast<int>(r.H.rows()) - 1)(rng);
    // A point of the box centre's projection onto facet f, moved off it.
    index::StateVector c = (r.lower + r.upper) / 2;
    const Eigen::Matrix<double, 1, 6> a = r.H.row(f);
    c -= (a.dot(c) - r.h(f)) * a.transpose();
    out.push_back({c + offset(rng) * a.transpose(), -1});
  }
  const auto A = index::state_matrix(mpc.problem().model);
  const auto B = index::input_matrix(mpc.problem().model);
  for (int t = 0; t < trajectories; ++t) {
    index::StateVector x = 0.6 * random_state_in_box(rng);
    int region = mpc.locate_first_hit(x);
    for (int k = 0; k < steps && region >= 0; ++k) {
      out.push_back({x, region});
      index::Control c;
      mpc.control_in(region, x, 0.0, &c);
      x = A * x + B * c.v;
      const int next = mpc.locate_first_hit(x);
      region = next;
    }
  }
  return out;
}

}  // namespace flatmpc::testing
