#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/partition/builder.hpp"
#include "flatmpc/partition/config.hpp"
#include "progress.hpp"

namespace flatmpc::app {

int run_build(const BuildArgs& a) {
  const std::string cmd = "build";
  if (a.threads < 0) return fail(cmd, "--threads must be >= 0", kExitUsage);
  const auto t0 = std::chrono::steady_clock::now();
  auto problem = partition::load_config(a.config);
  if (!problem) return fail(cmd, problem.error().message);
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
  auto built = partition::build_partition(problem.value(), options, certificate);
  progress.done();
  if (!built) return fail(cmd, built.error().message);
  const partition::CertificateStats& cert = built.value().certificate;
  // A store known to have holes is not written: the old file, if any, stays.
  const std::string holes = "the coverage certificate failed after " + std::to_string(cert.rounds) +
                            " passes: " + std::to_string(cert.uncovered) +
                            " feasible states beyond facets are in no region, " +
                            std::to_string(cert.lp_failures) + " facets could not be probed";
  if (built.value().data.regions.empty()) {
    return fail(cmd,
                "the problem has no critical region (is its feasible set empty?); nothing "
                "written");
  }
  if (!cert.certified() && !a.allow_holes) {
    return fail(cmd, holes + "; nothing written (--allow-holes writes it anyway)");
  }
  auto written = index::write_store(a.out, built.value().data);
  if (!written) return fail(cmd, written.error().message);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int threads = a.threads > 0
                          ? a.threads
                          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const auto& b = built.value();
  std::printf(
      "built %s from %s: %zu critical regions in %.2f s (%d threads; %lld active sets tested, "
      "%lld LPs); %.1f facets per region, smallest Chebyshev radius %.2e (%lld below 1e-6, "
      "%lld below 1e-4); store %llu bytes "
      "(%.1f bytes per region), checksum %016llx\n",
      a.out.c_str(), a.config.c_str(), b.data.regions.size(), seconds, threads, b.stats.candidates,
      b.stats.lps, b.mean_facets, b.min_radius, b.thinner_than_1e6, b.thinner_than_1e4,
      static_cast<unsigned long long>(written.value().bytes),
      b.data.regions.empty() ? 0.0 : double(written.value().bytes) / b.data.regions.size(),
      static_cast<unsigned long long>(written.value().checksum));
  std::printf(
      "coverage %s: %lld facet points checked in %d passes (%.2f s of the %.2f s); the "
      "certificate's seeds added %lld regions (%lld kept against a tie no set won)\n",
      cert.certified() ? "certified" : "NOT certified", cert.facet_points, cert.rounds,
      cert.seconds, seconds, cert.regions_added, cert.adopted);
  if (!cert.certified())
    std::printf("warning: %s; written because of --allow-holes\n", holes.c_str());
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
