#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <type_traits>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/partition/coverage.hpp"
#include "flatmpc/partition/validator.hpp"
#include "progress.hpp"

namespace flatmpc::app {
namespace {

constexpr int kUncoveredShown = 10;  // uncovered states printed as eval input lines

nlohmann::json coverage_json(const partition::CoverageReport& r) {
  nlohmann::json first = nlohmann::json::array();
  for (const auto& u : r.uncovered_points) {
    if (static_cast<int>(first.size()) == kUncoveredShown) break;
    first.push_back({{"x", std::vector<double>(u.x.data(), u.x.data() + u.x.size())},
                     {"region", u.region},
                     {"facet", u.facet},
                     {"active", u.active}});
  }
  return {{"coverage",
           {{"regions", r.regions},
            {"facets", r.facets},
            {"thin_facets", r.thin_facets},
            {"facet_points", r.facet_points},
            {"by_neighbor", r.by_neighbor},
            {"by_other_region", r.by_other},
            {"boundary", r.boundary},
            {"uncovered", r.uncovered},
            {"lp_failures", r.lp_failures},
            {"unknown", r.unknown},
            {"decided_by_simplex", r.decided_by_simplex},
            {"seconds", r.seconds},
            {"first_uncovered", first}}}};
}

template <class Solution>
int run_coverage(const VerifyArgs& a, const Solution& mpc) {
  const std::string cmd = "verify";
  Progress progress;
  partition::CoverageOptions options;
  options.threads = a.threads;
  options.max_reported = kUncoveredShown;
  options.progress = [&](long long done, long long total) {
    progress.show("verify --coverage: " + std::to_string(done) + " / " + std::to_string(total) +
                  " regions");
  };
  auto rep = partition::certify_coverage(mpc, options);
  progress.done();
  if (!rep) return fail(cmd, rep.error().message);
  const partition::CoverageReport& r = rep.value();
  if (a.json) {
    std::cout << coverage_json(r).dump() << '\n';
  } else {
    std::printf(
        "verify --coverage %s: %lld regions, %lld facets (%lld too thin to probe), %lld facet "
        "points checked in %.2f s: %lld held by the region across, %lld by another region, %lld "
        "beyond the feasible set, %lld uncovered, %lld unknown%s\n",
        a.store.c_str(), r.regions, r.facets, r.thin_facets, r.facet_points, r.seconds,
        r.by_neighbor, r.by_other, r.boundary, r.uncovered, r.unknown,
        r.lp_failures ? (", " + std::to_string(r.lp_failures) + " facet LPs failed").c_str() : "");
    // As eval input: {"x": [...]} for the quadcopter, {"theta": [...]} otherwise.
    const char* key = std::is_same_v<Solution, index::ExplicitMpc> ? "x" : "theta";
    for (const auto& u : r.uncovered_points) {
      std::printf("{\"%s\":[", key);
      for (Eigen::Index d = 0; d < u.x.size(); ++d) std::printf("%s%.17g", d ? "," : "", u.x(d));
      std::printf("]}\n");
    }
  }
  if (r.uncovered > 0)
    return fail(cmd, std::to_string(r.uncovered) +
                         " feasible states beyond facets are in no region (holes); the first are "
                         "printed above as eval input");
  if (r.lp_failures > 0)
    return fail(cmd, std::to_string(r.lp_failures) + " facets could not be probed (LP failures)");
  if (r.unknown > 0)
    return fail(cmd, std::to_string(r.unknown) +
                         " points the QP could not decide (it stopped on its iteration limit): "
                         "the certificate does not hold");
  return kExitOk;
}

// verify --samples: the store against the online QP of its own problem.
template <class Solution>
int run_samples(const VerifyArgs& a, const Solution& mpc) {
  const std::string cmd = "verify";
  Progress progress;
  partition::VerifyOptions options;
  options.samples = a.samples;
  options.progress = [&](long long done, long long total) {
    progress.show("verify: " + std::to_string(done) + " / " + std::to_string(total) + " states");
  };
  const partition::VerifyReport r = partition::verify_against_qp(mpc, options);
  progress.done();
  std::printf(
      "verify %s: %lld states (%lld feasible, %lld infeasible, %lld near the boundary) against "
      "the online QP: %lld mismatches, worst plan error %.2e (%lld feasible by less than 1e-6 "
      "and outside, tolerated)\n",
      a.store.c_str(), r.samples, r.feasible, r.infeasible, r.near_boundary, r.mismatches,
      r.worst_law_error, r.boundary_tolerated);
  if (!r.ok()) return fail(cmd, "first mismatch: " + r.first_failure);
  return kExitOk;
}

template <class Solution>
int verify_store(const VerifyArgs& a) {
  auto loaded = Solution::load(a.store);
  if (!loaded) return fail("verify", loaded.error().message);
  if (a.coverage) return run_coverage(a, loaded.value());
  return run_samples(a, loaded.value());
}

}  // namespace

int run_verify(const VerifyArgs& a) {
  const std::string cmd = "verify";
  if (a.samples < 1) return fail(cmd, "--samples must be >= 1", kExitUsage);
  if (a.threads < 0) return fail(cmd, "--threads must be >= 0", kExitUsage);
  if (a.json && !a.coverage) return fail(cmd, "--json needs --coverage", kExitUsage);
  if (index::peek_store_kind(a.store) != index::ProblemKind::kQuadcopter)
    return verify_store<index::ExplicitSolution>(a);
  return verify_store<index::ExplicitMpc>(a);
}

}  // namespace flatmpc::app
