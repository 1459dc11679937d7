// Per-query timings of `flatmpc bench` summarised (SPEC section 8's STATS
// object), shared by the quadcopter's workloads and those of the other
// problem kinds (bench_general.cpp).
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <vector>

namespace flatmpc::app {

struct Stats {
  double median = 0, p99 = 0, max = 0, mean = 0;
  double mean_candidates = -1;  // < 0: not a locator
  // The most regions one query tested and facets one walk crossed: a
  // locator's worst case in its own steps, beside its time.
  long long max_candidates = 0;
  long long max_walk_steps = 0;
  std::size_t memory_bytes = 0;
};

// The cost of one steady_clock reading pair (ns), subtracted from each query.
inline double clock_cost_ns() {
  std::vector<double> t(10000);
  for (double& v : t) {
    const auto a = std::chrono::steady_clock::now();
    const auto b = std::chrono::steady_clock::now();
    v = std::chrono::duration<double, std::nano>(b - a).count();
  }
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

// Median, p99, max and mean of per-query times, each less overhead.
inline Stats summarize(std::vector<double> ns, double overhead) {
  Stats s;
  for (double& v : ns) v = std::max(0.0, v - overhead);
  std::sort(ns.begin(), ns.end());
  s.median = ns[ns.size() / 2];
  s.p99 = ns[static_cast<std::size_t>(0.99 * (ns.size() - 1))];
  s.max = ns.back();
  double sum = 0;
  for (double v : ns) sum += v;
  s.mean = sum / ns.size();
  return s;
}

inline nlohmann::ordered_json to_json(const Stats& s) {
  nlohmann::ordered_json j = {
      {"median_ns", s.median}, {"p99_ns", s.p99}, {"max_ns", s.max}, {"mean_ns", s.mean}};
  if (s.mean_candidates >= 0) {
    j["mean_candidates"] = s.mean_candidates;
    j["max_candidates"] = s.max_candidates;
    j["max_walk_steps"] = s.max_walk_steps;
    j["memory_bytes"] = s.memory_bytes;
  }
  return j;
}

}  // namespace flatmpc::app
