#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/index/checksum_text.hpp"
#include "flatmpc/partition/builder.hpp"
#include "flatmpc/partition/config.hpp"
#include "progress.hpp"

namespace flatmpc::app {

int run_build(const BuildArgs& a) {
  const std::string cmd = "build";
  if (a.threads < 0) return fail(cmd, "--threads must be >= 0", kExitUsage);
  const auto t0 = std::chrono::steady_clock::now();
  auto problem = partition::load_problem_config(a.config);
  // A configuration that is read but wrong is bad input (exit 2); one that
  // cannot be read is a failure (exit 1), as for every command.
  if (!problem)
    return fail(cmd, problem.error().message,
                problem.error().code == index::ErrorCode::kBadConfig ? kExitUsage : kExitFailure);
  const partition::ProblemConfig& config = problem.value();
  partition::ExplorerOptions options;
  options.threads = a.threads;
  Progress progress;
  options.progress = [&](const partition::ExploreProgress& p) {
    char line[160];
    std::snprintf(line, sizeof line,
                  "build: %lld regions, %lld candidates tested, %lld open, %.0f regions/s",
                  p.regions, p.candidates, p.open, p.seconds > 0 ? p.regions / p.seconds : 0.0);
    progress.show(line);
  };
  partition::CertificateOptions certificate;
  certificate.on_round = [&](int round, long long regions) {
    progress.show("build: " + std::to_string(regions) + " regions; coverage certificate, pass " +
                  std::to_string(round));
  };
  auto stored = config.kind == index::ProblemKind::kQuadcopter
                    ? partition::build_store(config.quadcopter, a.out, options, certificate,
                                             a.allow_holes, "--allow-holes")
                    : partition::build_store(config.general, a.out, options, certificate,
                                             a.allow_holes, "--allow-holes");
  progress.done();
  if (!stored) {
    return fail(cmd, stored.error().message,
                stored.error().code == index::ErrorCode::kBadConfig ? kExitUsage : kExitFailure);
  }
  const partition::BuildResult& b = stored.value().built;
  const index::StoreFileInfo& file = stored.value().file;
  const partition::CertificateStats& cert = b.certificate;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int threads = a.threads > 0
                          ? a.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  std::printf(
      "built %s from %s: %zu critical regions in %.2f s (%d threads; %lld active sets tested, "
      "%lld LPs); %.1f facets per region, smallest Chebyshev radius %.2e (%lld below 1e-6, "
      "%lld below 1e-4); store %llu bytes "
      "(%.1f bytes per region), checksum %s\n",
      a.out.c_str(), a.config.c_str(), b.data.regions.size(), seconds, threads, b.stats.candidates,
      b.stats.lps, b.mean_facets, b.min_radius, b.thinner_than_1e6, b.thinner_than_1e4,
      static_cast<unsigned long long>(file.bytes),
      double(file.bytes) / static_cast<double>(b.data.regions.size()),
      index::checksum_text(file.checksum).c_str());
  std::printf(
      "coverage %s: %lld facet points checked in %d passes (%.2f s of the %.2f s), %lld "
      "unknown; the certificate's seeds added %lld regions (%lld kept against a tie no set "
      "won)\n",
      cert.certified() ? "certified" : "NOT certified", cert.facet_points, cert.rounds,
      cert.seconds, seconds, cert.unknown, cert.regions_added, cert.adopted);
  if (!cert.certified())
    std::printf("warning: %s; written because of --allow-holes\n",
                partition::describe_holes(cert).c_str());
  if (b.stats.undecided_lps > 0) {
    std::printf(
        "note: %lld LPs on degenerate regions were answered conservatively (half-space kept or box "
        "widened)\n",
        b.stats.undecided_lps);
  }
  if (b.stats.lp_failures > 0) {
    return fail(cmd, std::to_string(b.stats.lp_failures) +
                         " candidate regions could not be decided (LP failures); the store may "
                         "have holes: run flatmpc verify");
  }
  return kExitOk;
}

}  // namespace flatmpc::app
