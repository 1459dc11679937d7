// Workload: the paper's condensed MPC QP (9 variables, 60 constraints) solved
// cold (empty initial working set) at 20,000 random feasible states drawn
// uniformly from X with a fixed seed; and, for reference, random dense QPs of
// the same size. Besides Google Benchmark's mean per solve, the *_Percentiles
// cases time every solve on its own (steady_clock; the clock's own cost,
// measured and reported as clock_ns, is subtracted) and report the median,
// p99 and maximum in ns. The random QPs are 20 fixed (H, G) pairs with 100
// right-hand sides each (b = G z0 + slack, so feasible), as an MPC reuses its
// matrices; H = A'A + 0.1 I, entries of A, G, z0 standard normal, f ~ 10 N(0, 1).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <random>
#include <vector>

#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/partition/config.hpp"

namespace {

using flatmpc::index::Control;
using flatmpc::index::EvalStatus;
using flatmpc::index::LookupMode;
using flatmpc::index::OnlineMpc;
using flatmpc::index::StateVector;

constexpr int kStates = 20000;

struct Workload {
  OnlineMpc mpc;
  std::vector<StateVector> states;
};

Workload& paper_workload() {
  static Workload w = [] {
    auto problem = flatmpc::partition::load_config(FLATMPC_DATA_DIR "/paper.json");
    if (!problem) std::abort();
    auto mpc = OnlineMpc::create(problem.value());
    if (!mpc) std::abort();
    Workload out{std::move(mpc).value(), {}};
    std::mt19937_64 rng(2024);
    std::uniform_real_distribution<double> pos(-1.5, 1.5), vel(-1.0, 1.0);
    Control c;
    while (static_cast<int>(out.states.size()) < kStates) {
      StateVector x;
      x << pos(rng), pos(rng), pos(rng), vel(rng), vel(rng), vel(rng);
      if (out.mpc.evaluate(x, 0.0, LookupMode::kStrict, &c) == EvalStatus::kOk) {
        out.states.push_back(x);
      }
    }
    return out;
  }();
  return w;
}

double clock_overhead_ns() {
  using clk = std::chrono::steady_clock;
  std::vector<double> t(20000);
  for (double& v : t) {
    const auto a = clk::now();
    const auto b = clk::now();
    v = std::chrono::duration<double, std::nano>(b - a).count();
  }
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

void report_percentiles(benchmark::State& state, std::vector<double>& ns) {
  const double overhead = clock_overhead_ns();
  for (double& v : ns) v = std::max(0.0, v - overhead);
  std::sort(ns.begin(), ns.end());
  state.counters["median_ns"] = ns[ns.size() / 2];
  state.counters["p99_ns"] = ns[static_cast<size_t>(0.99 * (ns.size() - 1))];
  state.counters["max_ns"] = ns.back();
  state.counters["clock_ns"] = overhead;
}

void BM_PaperQpCold(benchmark::State& state) {
  Workload& w = paper_workload();
  Control c;
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(w.mpc.evaluate(w.states[i], 0.0, LookupMode::kStrict, &c));
    benchmark::DoNotOptimize(c.v);
    i = (i + 1) % w.states.size();
  }
}
BENCHMARK(BM_PaperQpCold);

void BM_PaperQpColdPercentiles(benchmark::State& state) {
  using clk = std::chrono::steady_clock;
  Workload& w = paper_workload();
  Control c;
  std::vector<double> ns;
  ns.reserve(w.states.size() * 4);
  for (auto _ : state) {
    for (const StateVector& x : w.states) {
      const auto a = clk::now();
      benchmark::DoNotOptimize(w.mpc.evaluate(x, 0.0, LookupMode::kStrict, &c));
      benchmark::DoNotOptimize(c.v);
      const auto b = clk::now();
      ns.push_back(std::chrono::duration<double, std::nano>(b - a).count());
    }
  }
  report_percentiles(state, ns);
}
BENCHMARK(BM_PaperQpColdPercentiles)->Iterations(3)->Unit(benchmark::kMillisecond);

struct DenseQps {
  std::vector<flatmpc::index::DenseQpSolver> solvers;
  std::vector<Eigen::VectorXd> f, b;
  std::vector<Eigen::MatrixXd> G;
};

DenseQps& random_qps() {
  static DenseQps q = [] {
    DenseQps out;
    std::mt19937_64 rng(7);
    std::normal_distribution<double> nd(0, 1);
    std::uniform_real_distribution<double> u(0, 1);
    for (int t = 0; t < 2000; ++t) {
      if (t % 100 != 0) {
        Eigen::VectorXd z0(9), f(9);
        for (int i = 0; i < 9; ++i) z0(i) = nd(rng), f(i) = 10 * nd(rng);
        Eigen::VectorXd b = out.G.back() * z0;
        for (int i = 0; i < 60; ++i) b(i) += u(rng);
        out.solvers.push_back(out.solvers.back());
        out.f.push_back(f);
        out.b.push_back(b);
        continue;
      }
      Eigen::MatrixXd A(9, 9), G(60, 9);
      for (int i = 0; i < 9; ++i)
        for (int j = 0; j < 9; ++j) A(i, j) = nd(rng);
      for (int i = 0; i < 60; ++i)
        for (int j = 0; j < 9; ++j) G(i, j) = nd(rng);
      Eigen::VectorXd z0(9), f(9);
      for (int i = 0; i < 9; ++i) z0(i) = nd(rng), f(i) = 10 * nd(rng);
      Eigen::VectorXd b = G * z0;
      for (int i = 0; i < 60; ++i) b(i) += u(rng);
      out.solvers.push_back(flatmpc::index::DenseQpSolver::create(
                                A.transpose() * A + 0.1 * Eigen::MatrixXd::Identity(9, 9), G)
                                .value());
      out.f.push_back(f);
      out.b.push_back(b);
      out.G.push_back(G);
    }
    return out;
  }();
  return q;
}

void BM_RandomDenseQp9x60Percentiles(benchmark::State& state) {
  using clk = std::chrono::steady_clock;
  DenseQps& q = random_qps();
  std::vector<double> ns;
  for (auto _ : state) {
    for (size_t i = 0; i < q.solvers.size(); ++i) {
      const auto a = clk::now();
      benchmark::DoNotOptimize(q.solvers[i].solve(q.f[i], q.b[i]));
      const auto b = clk::now();
      ns.push_back(std::chrono::duration<double, std::nano>(b - a).count());
    }
  }
  report_percentiles(state, ns);
}
BENCHMARK(BM_RandomDenseQp9x60Percentiles)->Iterations(5)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
