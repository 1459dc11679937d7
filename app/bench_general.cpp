// `flatmpc bench` on a store of kind mpqp or lti (SPEC section 13): the walk
// (the default locator), the R-tree, the sequential search and the online QP
// on the same parameters, in
// one run (with --interleave K taking turns every K queries):
//   cold:       random parameters of the domain the QP finds feasible
//               (fixed seed);
//   per_region: one interior point of every region (its Chebyshev centre),
//               where constraints are active and sampling hardly looks.
// Each query is timed alone and includes the whole answer (region, z, cost).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <iostream>
#include <random>

#include "bench_stats.hpp"
#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/partition/lp.hpp"

namespace flatmpc::app {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::ordered_json;

struct GeneralMethod {
  std::string name;
  std::function<void(const index::ParamVector&)> answer;
  long long* candidates = nullptr;  // a locator's regions tested
};

// Every method over qs (after one untimed pass), each query timed alone.
std::vector<Stats> time_all(std::vector<GeneralMethod>& methods,
                            const std::vector<index::ParamVector>& qs, long long interleave) {
  const double overhead = clock_cost_ns();
  std::vector<std::vector<double>> ns(methods.size());
  std::vector<long long> max_candidates(methods.size(), 0), total(methods.size(), 0);
  for (GeneralMethod& m : methods) {
    for (const auto& q : qs) m.answer(q);  // warm-up
  }
  auto timed = [&](std::size_t m, std::size_t from, std::size_t to) {
    for (std::size_t i = from; i < to; ++i) {
      const long long before = methods[m].candidates ? *methods[m].candidates : 0;
      const auto a = Clock::now();
      methods[m].answer(qs[i]);
      const auto b = Clock::now();
      ns[m].push_back(std::chrono::duration<double, std::nano>(b - a).count());
      if (methods[m].candidates) {
        const long long n = *methods[m].candidates - before;
        max_candidates[m] = std::max(max_candidates[m], n);
        total[m] += n;
      }
    }
  };
  const std::size_t k = interleave > 0 ? static_cast<std::size_t>(interleave) : qs.size();
  for (std::size_t from = 0; from < qs.size(); from += k) {
    for (std::size_t m = 0; m < methods.size(); ++m) timed(m, from, std::min(qs.size(), from + k));
  }
  std::vector<Stats> out;
  for (std::size_t m = 0; m < methods.size(); ++m) {
    Stats s = summarize(std::move(ns[m]), overhead);
    if (methods[m].candidates) {
      s.mean_candidates = static_cast<double>(total[m]) / static_cast<double>(qs.size());
      s.max_candidates = max_candidates[m];
    }
    out.push_back(s);
  }
  return out;
}

// The workloads: up to `queries` random parameters of the domain the QP
// finds feasible (fixed seed), and every region's Chebyshev centre (as many
// at most), shuffled.
void sample(const index::ExplicitSolution& s, index::DenseQpSolver& qp, long long queries,
            std::vector<index::ParamVector>* cold, std::vector<index::ParamVector>* per_region) {
  const index::CondensedMpqp& q = s.mpqp();
  Eigen::VectorXd lo, hi;
  q.domain.axis_bounds(&lo, &hi);
  std::mt19937_64 rng(7);
  const int n = s.num_parameters();
  for (long long tries = 0; static_cast<long long>(cold->size()) < queries && tries < 100 * queries;
       ++tries) {
    index::ParamVector th(n);
    for (int d = 0; d < n; ++d) th(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
    if (q.domain.max_violation(th) <= 0 &&
        qp.solve(q.linear_term(th), q.w + q.S * th) == index::QpOutcome::kOptimal)
      cold->push_back(th);
  }
  for (const index::SolutionRegion& r : s.regions()) {
    const Eigen::VectorXd start = 0.5 * (r.lower + r.upper);
    const partition::ChebyshevBall ball = partition::chebyshev_ball(r.H, r.h, start, 1e6);
    if (ball.ok) per_region->push_back(ball.center);
    if (static_cast<long long>(per_region->size()) >= queries) break;
  }
  std::shuffle(per_region->begin(), per_region->end(), rng);
}

// The human-readable table of out (run_bench_general's JSON).
void print_general(const BenchArgs& a, const index::ExplicitSolution& s,
                   const std::vector<GeneralMethod>& methods, const ordered_json& out) {
  std::printf("bench %s: %s, %d regions, %zu cold and %zu per-region queries (ns)\n",
              a.store.c_str(), index::to_string(s.problem().kind), s.num_regions(),
              out["queries"].get<std::size_t>(), out["per_region_queries"].get<std::size_t>());
  for (const char* w : {"cold", "per_region"}) {
    if (!out.contains(w)) continue;
    for (const auto& m : methods) {
      const auto& j = out[w][m.name];
      const std::string candidates =
          j.contains("mean_candidates")
              ? "  candidates " + std::to_string(j["mean_candidates"].get<double>())
              : "";
      std::printf("  %-10s %-9s median %9.0f  p99 %9.0f  max %9.0f%s\n", w, m.name.c_str(),
                  j["median_ns"].get<double>(), j["p99_ns"].get<double>(),
                  j["max_ns"].get<double>(), candidates.c_str());
    }
  }
}

}  // namespace

int run_bench_general(const BenchArgs& a) {
  const std::string cmd = "bench";
  auto loaded = index::ExplicitSolution::load(a.store);
  if (!loaded) return fail(cmd, loaded.error().message);
  const index::ExplicitSolution& s = loaded.value();
  const index::CondensedMpqp& q = s.mpqp();
  auto solver = index::DenseQpSolver::create(q.H, q.G);
  if (!solver) return fail(cmd, solver.error().message);
  index::DenseQpSolver& qp = solver.value();

  std::vector<index::ParamVector> cold, per_region;
  sample(s, qp, a.queries, &cold, &per_region);
  if (cold.empty()) return fail(cmd, "no feasible parameter found by sampling the domain");

  long long walk_candidates = 0, rtree_candidates = 0, linear_candidates = 0;
  index::SolutionAnswer answer;
  std::vector<GeneralMethod> methods = {
      {"walk",
       [&](const index::ParamVector& th) {
         const int id = s.locate(th, &walk_candidates);
         if (id >= 0) s.answer_in(id, th, &answer);
       },
       &walk_candidates},
      {"rtree",
       [&](const index::ParamVector& th) {
         const int id = s.locate_rtree(th, &rtree_candidates);
         if (id >= 0) s.answer_in(id, th, &answer);
       },
       &rtree_candidates},
      {"linear",
       [&](const index::ParamVector& th) {
         const int id = s.locate_linear(th, &linear_candidates);
         if (id >= 0) s.answer_in(id, th, &answer);
       },
       &linear_candidates},
      {"online_qp",
       [&](const index::ParamVector& th) {
         if (qp.solve(q.linear_term(th), q.w + q.S * th) == index::QpOutcome::kOptimal) {
           answer.z = qp.z().head(s.num_outputs());
           answer.cost = q.cost(th, qp.z());
         }
       },
       nullptr},
  };
  ordered_json out = {{"kind", index::to_string(s.problem().kind)}, {"regions", s.num_regions()},
                      {"store_bytes", s.file_info().bytes},         {"queries", cold.size()},
                      {"per_region_queries", per_region.size()},    {"interleave", a.interleave}};
  ordered_json speedup;
  for (const auto& [name, qs] : {std::pair{"cold", &cold}, std::pair{"per_region", &per_region}}) {
    if (qs->empty()) continue;
    const std::vector<Stats> st = time_all(methods, *qs, a.interleave);
    ordered_json w;
    for (std::size_t m = 0; m < methods.size(); ++m) {
      w[methods[m].name] = to_json(st[m]);
      if (methods[m].candidates) w[methods[m].name]["memory_bytes"] = s.memory_bytes();
    }
    out[name] = w;
    speedup[name] = {{"walk_vs_linear", st[2].median / std::max(st[0].median, 1.0)},
                     {"rtree_vs_linear", st[2].median / std::max(st[1].median, 1.0)},
                     {"walk_vs_online_qp", st[3].median / std::max(st[0].median, 1.0)},
                     {"walk_vs_online_qp_p99", st[3].p99 / std::max(st[0].p99, 1.0)}};
  }
  out["speedup"] = speedup;
  if (a.json) {
    std::cout << out.dump() << '\n';
    return kExitOk;
  }
  print_general(a, s, methods, out);
  return kExitOk;
}

}  // namespace flatmpc::app
