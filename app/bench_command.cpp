// `flatmpc bench` (SPEC section 8). Workloads, the same for every method:
//  cold:       random states of X that the online QP finds feasible (fixed
//              seed), no hint;
//  constrained: cold states whose QP optimum has an active row;
//  miss:       states of X where the QP is infeasible (strict mode's
//              outside_feasible_set answer);
//  per_region: one interior point of every region (its Chebyshev centre),
//              no hint: the states where constraints are active and
//              uniform sampling hardly looks, so the worst case (issue 26);
//  trajectory: closed-loop runs of the linear model under the explicit law
//              from random starts in 0.8 X, each state with the previous
//              step's region as hint (the walk) or the previous active set
//              as warm start (online_qp).
// Each query is timed alone with steady_clock (its own cost, measured and
// subtracted) and includes the whole answer: region, plan, u = phi_psi(v),
// cost. Before its timed pass every method answers a warm-up set (other
// states of the same kind, untimed, at most kWarmUpSeconds), so that the
// figures are the steady state of a process that serves queries, not the
// first touch of memory the previous method evicted. With --interleave K the
// methods instead take turns every K queries over the same states, so that
// they share the caches as the parts of a busy process do (the honest tail).
// Ratios are taken within this one run.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>

#include "bench_stats.hpp"
#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/index/region_points.hpp"
#include "flatmpc/index/store.hpp"
#include "flatmpc/index/tree_locator.hpp"
#include "progress.hpp"

namespace flatmpc::app {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::ordered_json;

constexpr double kWarmUpSeconds = 1.0;

struct Query {
  index::StateVector x;
  int hint = -1;
  std::vector<int> warm;  // the previous step's active set (online_qp)
};

// Runs answer(q) over qs untimed, for at most kWarmUpSeconds.
template <typename Answer>
void warm_up(const std::vector<Query>& qs, Answer answer) {
  const auto until = Clock::now() + std::chrono::duration<double>(kWarmUpSeconds);
  for (std::size_t i = 0; i < qs.size(); ++i) {
    answer(qs[i]);
    if (i % 64 == 63 && Clock::now() > until) break;
  }
}

// One method under test: answers a query (locate + the control, or the
// online solve); a locator's candidates and memory go into its Stats.
struct Method {
  std::string name;
  std::function<void(const Query&)> answer;
  const index::Locator* locator = nullptr;
  index::LocateStats* stats = nullptr;
};

// Times every method on qs after an untimed warm-up on warm. interleave 0:
// one whole pass per method in turn; K > 0: the methods take turns every K
// queries over the same list, so that they share the caches as the parts of
// a process that does other work between control steps do.
std::map<std::string, Stats> time_methods(const std::vector<Method>& methods,
                                          const std::vector<Query>& qs,
                                          const std::vector<Query>& warm, long long interleave,
                                          double overhead) {
  std::vector<std::vector<double>> ns(methods.size());
  for (auto& v : ns) v.reserve(qs.size());
  std::vector<long long> max_candidates(methods.size(), 0), max_steps(methods.size(), 0);
  auto timed = [&](std::size_t m, std::size_t from, std::size_t to) {
    index::LocateStats* st = methods[m].stats;
    for (std::size_t i = from; i < to; ++i) {
      const long long candidates = st ? st->candidates : 0;
      const long long steps = st ? st->walk_steps : 0;
      const auto a = Clock::now();
      methods[m].answer(qs[i]);
      const auto b = Clock::now();
      ns[m].push_back(std::chrono::duration<double, std::nano>(b - a).count());
      if (st) {
        max_candidates[m] = std::max(max_candidates[m], st->candidates - candidates);
        max_steps[m] = std::max(max_steps[m], static_cast<long long>(st->walk_steps) - steps);
      }
    }
  };
  if (interleave <= 0) {
    for (std::size_t m = 0; m < methods.size(); ++m) {
      warm_up(warm, methods[m].answer);
      if (methods[m].stats) *methods[m].stats = {};
      timed(m, 0, qs.size());
    }
  } else {
    for (const Method& m : methods) warm_up(warm, m.answer);
    for (const Method& m : methods) {
      if (m.stats) *m.stats = {};
    }
    const auto k = static_cast<std::size_t>(interleave);
    for (std::size_t from = 0; from < qs.size(); from += k) {
      for (std::size_t m = 0; m < methods.size(); ++m)
        timed(m, from, std::min(qs.size(), from + k));
    }
  }
  std::map<std::string, Stats> out;
  for (std::size_t m = 0; m < methods.size(); ++m) {
    Stats st = summarize(std::move(ns[m]), overhead);
    if (methods[m].locator) {
      st.mean_candidates =
          methods[m].stats ? static_cast<double>(methods[m].stats->candidates) / qs.size() : 0.0;
      st.memory_bytes = methods[m].locator->memory_bytes();
      st.max_candidates = max_candidates[m];
      st.max_walk_steps = max_steps[m];
    }
    out[methods[m].name] = st;
  }
  return out;
}

// The states of every workload, and of its warm-up set (other states of the
// same kind, another seed).
struct Workloads {
  std::vector<Query> cold, traj, warm_cold, warm_traj, constrained, warm_constrained, miss,
      warm_miss, per_region, warm_per_region;
};

// One interior point of every region (at most max_regions of them, evenly
// spread over the ids), in a fixed shuffled order; the warm-up set is the
// same kind of state in another order.
void sample_per_region(const index::ExplicitMpc& mpc, long long max_regions, Workloads* w) {
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  const auto n = static_cast<long long>(centres.size());
  const long long take = std::min(n, max_regions);
  for (long long k = 0; k < take; ++k) {
    w->per_region.push_back({centres[static_cast<std::size_t>(k * n / take)].x, -1, {}});
  }
  w->warm_per_region = w->per_region;
  std::mt19937_64 rng(20261219);
  std::shuffle(w->per_region.begin(), w->per_region.end(), rng);
  std::shuffle(w->warm_per_region.begin(), w->warm_per_region.end(), rng);
}

index::Result<Workloads> sample_workloads(const index::ExplicitMpc& mpc, index::OnlineMpc& online,
                                          long long queries) {
  Eigen::VectorXd lo, hi;
  mpc.problem().mpc.X.axis_bounds(&lo, &hi);
  auto rtree = index::make_locator("rtree", mpc);
  const auto A = index::state_matrix(mpc.problem().model);
  const auto B = index::input_matrix(mpc.problem().model);
  index::Control c;
  // n random feasible states of X (cold), and n states along closed-loop
  // runs from random starts in 0.8 X (trajectory), from one seed.
  auto sample = [&](std::uint64_t seed, long long n, std::vector<Query>* cold,
                    std::vector<Query>* traj) {
    std::mt19937_64 rng(seed);
    auto uniform = [&](double scale) {
      index::StateVector x;
      for (int d = 0; d < index::kStateDim; ++d) {
        x(d) = scale * std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
      }
      return x;
    };
    for (long long tries = 0; static_cast<long long>(cold->size()) < n && tries < 100 * n;
         ++tries) {
      const index::StateVector x = uniform(1.0);
      if (online.evaluate(x, 0.0, index::LookupMode::kStrict, &c) == index::EvalStatus::kOk)
        cold->push_back({x, -1, {}});
    }
    for (long long run = 0; static_cast<long long>(traj->size()) < n && run < n; ++run) {
      index::StateVector x = uniform(0.8);
      int prev = -1;
      std::vector<int> warm;
      for (int k = 0; k < 200 && static_cast<long long>(traj->size()) < n; ++k) {
        const int id = rtree->locate(x);
        if (id < 0) break;
        if (prev >= 0) traj->push_back({x, prev, warm});
        online.evaluate(x, 0.0, index::LookupMode::kStrict, &c);
        warm = online.solver().active_set();
        mpc.control_in(id, x, 0.0, &c);
        x = A * x + B * c.v;
        prev = id;
      }
    }
  };
  Workloads w;
  sample(20261213, queries, &w.cold, &w.traj);
  sample(20261214, queries, &w.warm_cold, &w.warm_traj);
  if (w.cold.empty() || w.traj.empty() || w.warm_cold.empty() || w.warm_traj.empty())
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "could not sample feasible states from the store's X");
  // constrained: cold states whose QP optimum has an active row (rejection
  // sampled); miss: states of X where the QP is infeasible (strict mode's
  // outside_feasible_set answer).
  auto sample_kind = [&](std::uint64_t seed, long long n, bool want_miss) {
    std::mt19937_64 rng(seed);
    std::vector<Query> out;
    for (long long tries = 0; static_cast<long long>(out.size()) < n && tries < 1000 * n; ++tries) {
      index::StateVector x;
      for (int d = 0; d < index::kStateDim; ++d)
        x(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
      const bool ok =
          online.evaluate(x, 0.0, index::LookupMode::kStrict, &c) == index::EvalStatus::kOk;
      if (want_miss ? !ok : ok && !online.solver().active_set().empty()) out.push_back({x, -1, {}});
    }
    return out;
  };
  w.constrained = sample_kind(20261215, queries, false);
  w.warm_constrained = sample_kind(20261216, queries, false);
  w.miss = sample_kind(20261217, std::min(queries, 5000LL), true);
  w.warm_miss = sample_kind(20261218, std::min(queries, 5000LL), true);
  if (w.constrained.empty() || w.miss.empty())
    return index::make_error(
        index::ErrorCode::kInvalidArgument,
        "could not sample constrained and infeasible states from the store's X");
  // Every region of the paper's store (20,125) with the main job's 20,000
  // queries; a larger store is sampled.
  sample_per_region(mpc, std::max(queries, 25000LL), &w);
  return w;
}

// Every locator's ratios against linear (the paper's sequential search),
// first_hit (our early-exit scan; its median is the cost of region 0, tested
// first) and the online QP.
// What the loaded store holds, per part (issue 15): the regions (their
// half-spaces, plans, ids) and each locator's own tables, in bytes of the
// containers (allocator overhead not counted), and the process's resident
// set now (everything: the binary, the regions, every locator built).
ordered_json memory_json(const index::ExplicitMpc& mpc, const std::map<std::string, Stats>& cold) {
  ordered_json locators;
  for (const auto& [name, st] : cold) {
    if (st.memory_bytes > 0) locators[name] = st.memory_bytes;
  }
  long rss_kb = -1;
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("VmRSS:", 0) == 0) rss_kb = std::stol(line.substr(6));
  }
  const index::ExplicitMpc::MemoryParts parts = mpc.memory_parts();
  return {
      {"regions_bytes", mpc.memory_bytes()},
      {"regions_bytes_per_region",
       mpc.regions().empty() ? 0.0 : double(mpc.memory_bytes()) / mpc.regions().size()},
      {"regions_parts",
       {{"views", parts.views}, {"rows", parts.rows}, {"ids", parts.ids}, {"laws", parts.laws}}},
      {"locator_bytes", locators},
      {"process_rss_kb", rss_kb}};
}

ordered_json ratios(const std::map<std::string, Stats>& s) {
  ordered_json r;
  auto ratio = [](double base, double value) { return base / std::max(1.0, value); };
  for (const auto& [name, st] : s) {
    if (name == "linear" || name == "first_hit" || name == "online_qp") continue;
    r[name + "_vs_linear"] = ratio(s.at("linear").median, st.median);
    r[name + "_vs_linear_p99"] = ratio(s.at("linear").p99, st.p99);
    r[name + "_vs_first_hit"] = ratio(s.at("first_hit").median, st.median);
    r[name + "_vs_first_hit_mean"] = ratio(s.at("first_hit").mean, st.mean);
    r[name + "_vs_first_hit_p99"] = ratio(s.at("first_hit").p99, st.p99);
    r[name + "_vs_online_qp"] = ratio(s.at("online_qp").median, st.median);
    r[name + "_vs_online_qp_p99"] = ratio(s.at("online_qp").p99, st.p99);
  }
  return r;
}

// The human-readable form: the paper's TAB. 1 beside ours, every method's
// figures, and the ratios.
// The TAB. 1 footnotes: the best locator against the paper's scan and the
// online QP, per workload.
template <class Best>
void print_ratios(const std::string& best, std::map<std::string, Stats>& cs,
                  std::map<std::string, Stats>& ks, std::map<std::string, Stats>& ps,
                  const Best& best_locator) {
  std::printf(
      "\n%s against linear (the paper's sequential search): %.0fx at the median, %.0fx at p99; "
      "against the online QP: %.2fx at the median, %.2fx at p99 (cold, same queries).\n",
      best.c_str(), cs["linear"].median / std::max(1.0, cs[best].median),
      cs["linear"].p99 / std::max(1.0, cs[best].p99),
      cs["online_qp"].median / std::max(1.0, cs[best].median),
      cs["online_qp"].p99 / std::max(1.0, cs[best].p99));
  const std::string kbest = best_locator(ks);
  std::printf(
      "%s against the online QP where a constraint is active: %.2fx at the median, %.2fx at "
      "p99.\n",
      kbest.c_str(), ks["online_qp"].median / std::max(1.0, ks[kbest].median),
      ks["online_qp"].p99 / std::max(1.0, ks[kbest].p99));
  const std::string pbest = best_locator(ps);
  std::printf(
      "%s against the online QP at one interior point of every region: %.2fx at the median, "
      "%.2fx at p99 (max %.1f us against %.1f us).\n",
      pbest.c_str(), ps["online_qp"].median / std::max(1.0, ps[pbest].median),
      ps["online_qp"].p99 / std::max(1.0, ps[pbest].p99), ps[pbest].max / 1e3,
      ps["online_qp"].max / 1e3);
  std::printf("%s against first_hit: %.2fx at the median, %.1fx on average, %.0fx at p99.\n",
              best.c_str(), cs["first_hit"].median / std::max(1.0, cs[best].median),
              cs["first_hit"].mean / std::max(1.0, cs[best].mean),
              cs["first_hit"].p99 / std::max(1.0, cs[best].p99));
}

void print_tab1(const index::ExplicitMpc& mpc, const Workloads& w, long long interleave,
                std::map<std::string, Stats>& cs, std::map<std::string, Stats>& ts,
                std::map<std::string, Stats>& ks, std::map<std::string, Stats>& ms,
                std::map<std::string, Stats>& ps,
                const std::vector<std::unique_ptr<index::Locator>>& locators) {
  // The fastest point location at the median (not the scans, not the QP).
  auto best_locator = [](std::map<std::string, Stats>& stats) {
    std::string best = "rtree";
    for (const auto& [name, st] : stats) {
      if (name != "linear" && name != "first_hit" && name != "online_qp" &&
          st.median < stats[best].median)
        best = name;
    }
    return best;
  };
  const std::string best = best_locator(cs);
  std::printf(
      "TAB. 1 (the paper, MPT3)  vs  flatmpc, %zu cold, %zu trajectory, %zu constrained, %zu "
      "infeasible and %zu per-region queries (%s)\n\n",
      w.cold.size(), w.traj.size(), w.constrained.size(), w.miss.size(), w.per_region.size(),
      interleave > 0
          ? ("methods interleaved every " + std::to_string(interleave) + " queries").c_str()
          : "one pass per method");
  std::printf("%-34s %14s %14s\n", "", "paper", "flatmpc");
  std::printf("%-34s %14s %14zu\n", "Number of regions (M)", "19612", mpc.regions().size());
  std::printf("%-34s %14s %11.1f us\n", "Average time, sequential search", "34.79 ms",
              cs["linear"].mean / 1e3);
  std::printf("%-34s %14s %11.1f us\n", "Average time, first hit", "-", cs["first_hit"].mean / 1e3);
  std::printf("%-34s %14s %11.3f us\n", ("Average computation time, " + best).c_str(), "-",
              cs[best].mean / 1e3);
  std::printf("%-34s %14s %11.1f KB\n", "Size of exported data", "45 MB",
              mpc.file_info().bytes / 1e3);
  std::printf("%-34s %14s %11.1f MB\n", "Regions in memory (loaded)", "-",
              mpc.memory_bytes() / 1e6);
  std::printf("\n%-12s %-10s %10s %10s %10s %12s %9s %9s\n", "workload", "method", "median us",
              "p99 us", "max us", "candidates", "most", "steps");
  auto row = [](const char* w, const std::string& n, const Stats& s) {
    const bool loc = s.mean_candidates >= 0;
    std::printf("%-12s %-10s %10.3f %10.3f %10.1f %12s %9s %9s\n", w, n.c_str(), s.median / 1e3,
                s.p99 / 1e3, s.max / 1e3,
                loc ? std::to_string(s.mean_candidates).substr(0, 8).c_str() : "-",
                loc ? std::to_string(s.max_candidates).c_str() : "-",
                loc ? std::to_string(s.max_walk_steps).c_str() : "-");
  };
  for (const auto& [n, s] : cs) row("cold", n, s);
  for (const auto& [n, s] : ts) row("trajectory", n, s);
  for (const auto& [n, s] : ks) row("constrained", n, s);
  for (const auto& [n, s] : ms) row("miss", n, s);
  for (const auto& [n, s] : ps) row("per_region", n, s);
  print_ratios(best, cs, ks, ps, best_locator);
  for (const auto& loc : locators) {
    if (const auto* tree = dynamic_cast<const index::TreeLocator*>(loc.get())) {
      const index::TreeShape& t = tree->shape();
      std::printf(
          "tree: depth %d, %lld leaves, at most %d regions (%lld rows) in a leaf, built in %.1f "
          "s.\n",
          t.depth, t.leaves, t.max_leaf, t.max_leaf_rows, t.build_seconds);
    }
  }
}

// The methods of one workload: every locator (the walk only with hints:
// without one it is its cold locator), then the online QP (warm-started
// with hints). Each locator counts its work in (*locate_stats)[i].
std::vector<Method> workload_methods(const index::ExplicitMpc& mpc, index::OnlineMpc& online,
                                     const std::vector<std::unique_ptr<index::Locator>>& locators,
                                     std::vector<index::LocateStats>* locate_stats, bool hinted) {
  std::vector<Method> out;
  for (std::size_t i = 0; i < locators.size(); ++i) {
    const index::Locator* loc = locators[i].get();
    if (loc->name() == "walk" && !hinted) continue;
    index::LocateStats* st = &(*locate_stats)[i];
    out.push_back({loc->name(),
                   [&mpc, loc, st, hinted](const Query& q) {
                     index::Control ctl;
                     const int id = loc->locate(q.x, hinted ? q.hint : -1, st);
                     if (id >= 0) mpc.control_in(id, q.x, 0.0, &ctl);
                   },
                   loc, st});
  }
  out.push_back({"online_qp", [&online, hinted](const Query& q) {
                   index::Control ctl;
                   online.evaluate(q.x, 0.0, index::LookupMode::kStrict, &ctl,
                                   hinted ? std::span<const int>(q.warm) : std::span<const int>());
                 }});
  return out;
}

}  // namespace

int run_bench(const BenchArgs& a) {
  const std::string cmd = "bench";
  if (a.queries < 100) return fail(cmd, "--queries must be >= 100", kExitUsage);
  if (index::peek_store_kind(a.store) != index::ProblemKind::kQuadcopter)
    return run_bench_general(a);
  auto loaded = index::ExplicitMpc::load(a.store);
  if (!loaded) return fail(cmd, loaded.error().message);
  const index::ExplicitMpc& mpc = loaded.value();
  auto created = index::OnlineMpc::create(mpc.problem());
  if (!created) return fail(cmd, created.error().message);
  index::OnlineMpc& online = created.value();
  Progress progress;

  auto sampled = sample_workloads(mpc, online, a.queries);
  if (!sampled) return fail(cmd, sampled.error().message);
  const Workloads& w = sampled.value();

  const double overhead = clock_cost_ns();
  std::vector<std::unique_ptr<index::Locator>> locators;
  for (const std::string& name : index::locator_names())
    locators.push_back(index::make_locator(name, mpc));
  std::vector<index::LocateStats> locate_stats(locators.size());
  auto methods = [&](bool hinted) {
    return workload_methods(mpc, online, locators, &locate_stats, hinted);
  };
  auto measure = [&](const char* label, const std::vector<Query>& qs,
                     const std::vector<Query>& warm, bool hinted, ordered_json* out) {
    progress.show(std::string("bench: ") + label);
    auto stats = time_methods(methods(hinted), qs, warm, a.interleave, overhead);
    for (const auto& [name, st] : stats) (*out)[name] = to_json(st);
    return stats;
  };
  ordered_json cold_j, traj_j, constrained_j, miss_j, per_region_j;
  std::map<std::string, Stats> cs = measure("cold", w.cold, w.warm_cold, false, &cold_j);
  std::map<std::string, Stats> ts = measure("trajectory", w.traj, w.warm_traj, true, &traj_j);
  std::map<std::string, Stats> ks =
      measure("constrained", w.constrained, w.warm_constrained, false, &constrained_j);
  std::map<std::string, Stats> ms = measure("miss", w.miss, w.warm_miss, false, &miss_j);
  std::map<std::string, Stats> ps =
      measure("per_region", w.per_region, w.warm_per_region, false, &per_region_j);
  progress.done();

  ordered_json out = {{"regions", mpc.regions().size()},
                      {"store_bytes", mpc.file_info().bytes},
                      {"queries", w.cold.size()},
                      {"trajectory_queries", w.traj.size()},
                      {"constrained_queries", w.constrained.size()},
                      {"miss_queries", w.miss.size()},
                      {"per_region_queries", w.per_region.size()},
                      {"interleave", a.interleave},
                      {"cold", cold_j},
                      {"trajectory", traj_j},
                      {"constrained", constrained_j},
                      {"miss", miss_j},
                      {"per_region", per_region_j},
                      {"memory", memory_json(mpc, cs)},
                      {"speedup",
                       {{"cold", ratios(cs)},
                        {"trajectory", ratios(ts)},
                        {"constrained", ratios(ks)},
                        {"miss", ratios(ms)},
                        {"per_region", ratios(ps)}}}};
  if (a.json) {
    std::cout << out.dump() << '\n';
    return kExitOk;
  }
  print_tab1(mpc, w, a.interleave, cs, ts, ks, ms, ps, locators);
  return kExitOk;
}

}  // namespace flatmpc::app
