#include <cstdio>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/partition/validator.hpp"
#include "progress.hpp"

namespace flatmpc::app {

int run_verify(const VerifyArgs& a) {
  const std::string cmd = "verify";
  if (a.samples < 1) return fail(cmd, "--samples must be >= 1", kExitUsage);
  auto mpc = index::ExplicitMpc::load(a.store);
  if (!mpc) return fail(cmd, mpc.error().message);
  Progress progress;
  partition::VerifyOptions options;
  options.samples = a.samples;
  options.progress = [&](long long done, long long total) {
    progress.show("verify: " + std::to_string(done) + " / " + std::to_string(total) + " states");
  };
  const partition::VerifyReport r = partition::verify_against_qp(mpc.value(), options);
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

}  // namespace flatmpc::app
