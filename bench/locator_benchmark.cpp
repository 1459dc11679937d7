// Google Benchmark of each locator on the paper's store: the mean time of a
// whole answer (locate + region, plan, u = phi_psi(v), cost) over 20,000
// random feasible states of X (fixed seed), cold (no hint), and for the walk
// along closed-loop trajectories with the previous region as hint. The
// store is data/paper.fmpc, or the file named by FLATMPC_STORE; it is built
// with `flatmpc build` (scripts/run.sh does). Percentiles side by side with
// the online QP come from `flatmpc bench`.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <vector>

#include "flatmpc/flatmpc.hpp"

namespace {

using flatmpc::Control;
using flatmpc::StateVector;

struct Workload {
  std::shared_ptr<flatmpc::Controller> controller;
  std::vector<std::pair<StateVector, int>> cold;        // state, -1
  std::vector<std::pair<StateVector, int>> trajectory;  // state, previous region
};

const Workload& workload() {
  static const Workload w = [] {
    const char* env = std::getenv("FLATMPC_STORE");
    const std::string path = env ? env : FLATMPC_DATA_DIR "/paper.fmpc";
    auto opened = flatmpc::Controller::open(path, "first_hit");
    if (!opened) {
      std::fprintf(stderr, "locator_benchmark: %s (run flatmpc build first)\n",
                   opened.error().message.c_str());
      std::exit(1);
    }
    Workload out;
    out.controller = std::make_shared<flatmpc::Controller>(std::move(opened).value());
    const auto& mpc = out.controller->mpc();
    Eigen::VectorXd lo, hi;
    mpc.problem().mpc.X.axis_bounds(&lo, &hi);
    std::mt19937_64 rng(2025);
    auto draw = [&](double scale) {
      StateVector x;
      for (int d = 0; d < flatmpc::index::kStateDim; ++d)
        x(d) = scale * std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
      return x;
    };
    while (out.cold.size() < 20000) {
      const StateVector x = draw(1.0);
      if (mpc.locate_first_hit(x) >= 0) out.cold.emplace_back(x, -1);
    }
    const auto A = flatmpc::index::state_matrix(mpc.problem().model);
    const auto B = flatmpc::index::input_matrix(mpc.problem().model);
    while (out.trajectory.size() < 20000) {
      StateVector x = draw(0.8);
      int prev = mpc.locate_first_hit(x);
      for (int k = 0; k < 200 && prev >= 0 && out.trajectory.size() < 20000; ++k) {
        Control c;
        mpc.control_in(prev, x, 0.0, &c);
        x = A * x + B * c.v;
        const int next = mpc.locate_first_hit(x);
        if (next >= 0) out.trajectory.emplace_back(x, prev);
        prev = next;
      }
    }
    return out;
  }();
  return w;
}

// Cycles over the states of one workload; hinted: pass the previous region.
template <typename Queries>
void run(benchmark::State& state, const std::string& name, const Queries& queries, bool hinted) {
  auto ctl = workload().controller->with_locator(name);
  if (!ctl) {
    state.SkipWithError(ctl.error().message.c_str());
    return;
  }
  Control c;
  size_t i = 0;
  for (auto _ : state) {
    const auto& [x, hint] = queries[i];
    benchmark::DoNotOptimize(
        ctl.value().evaluate(x, 0.0, &c, flatmpc::LookupMode::kStrict, hinted ? hint : -1));
    benchmark::DoNotOptimize(c.v);
    if (++i == queries.size()) i = 0;
  }
  state.counters["memory_bytes"] = static_cast<double>(ctl.value().locator().memory_bytes());
}

void BM_Cold(benchmark::State& state, const std::string& name) {
  run(state, name, workload().cold, false);
}

void BM_Trajectory(benchmark::State& state, const std::string& name) {
  run(state, name, workload().trajectory, true);
}

const bool registered = [] {
  for (const std::string& name : flatmpc::Controller::locator_names()) {
    if (name != "walk") benchmark::RegisterBenchmark(("cold/" + name).c_str(), BM_Cold, name);
    benchmark::RegisterBenchmark(("trajectory/" + name).c_str(), BM_Trajectory, name);
  }
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
