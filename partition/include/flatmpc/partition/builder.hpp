// `flatmpc build`: configuration -> condensed mpQP -> explored regions ->
// coverage certificate (seeding the walk again where it finds holes) ->
// store data (regions sorted by active set: deterministic).
#pragma once

#include <string>
#include <vector>

#include "flatmpc/index/store.hpp"
#include "flatmpc/partition/coverage.hpp"
#include "flatmpc/partition/explorer.hpp"

namespace flatmpc::partition {

struct CertificateOptions {
  CoverageOptions coverage;
  // Rounds of "certify, seed the walk at the uncovered states, walk again";
  // 0 skips the certificate.
  int max_rounds = 8;
  // Called when a round of the certificate starts (round from 1).
  std::function<void(int round, long long regions)> on_round;
};

struct CertificateStats {
  int rounds = 0;               // certificate passes run
  long long facet_points = 0;   // points checked, over all passes
  long long regions_added = 0;  // regions found from the seeds the certificate gave
  long long adopted = 0;        // of those, kept by Explorer::adopt_region_at()
  long long uncovered = 0;      // left uncovered by the last pass (0: certified)
  long long lp_failures = 0;    // facets the last pass could not probe
  long long unknown = 0;        // points the last pass's QP could not decide
  double seconds = 0.0;         // in the certificate (the walks it seeded excluded)
  // The last pass's first uncovered states (at most kFirstUncovered), for
  // the refusal to name: `flatmpc eval` or the QP can be asked about them.
  static constexpr int kFirstUncovered = 3;
  std::vector<index::ParamVector> first_uncovered;
  bool certified() const {
    return rounds > 0 && uncovered == 0 && lp_failures == 0 && unknown == 0;
  }
};

struct BuildResult {
  index::StoreData data;
  ExploreStats stats;
  CertificateStats certificate;
  double min_radius = 0.0;         // smallest Chebyshev radius among the regions
  double mean_facets = 0.0;        // facets per region
  long long thinner_than_1e6 = 0;  // regions with Chebyshev radius below 1e-6
  long long thinner_than_1e4 = 0;  // and below 1e-4
};

index::Result<BuildResult> build_partition(const index::Problem& problem,
                                           const ExplorerOptions& options,
                                           const CertificateOptions& certificate = {});
// The same for a problem of kind mpqp or lti (SPEC section 13).
index::Result<BuildResult> build_partition(const index::GeneralProblem& problem,
                                           const ExplorerOptions& options,
                                           const CertificateOptions& certificate = {});

// What a failed certificate left: passes, uncovered states, unprobed facets.
std::string describe_holes(const CertificateStats& certificate);

// build_partition() written to a store at out, as `flatmpc build` and
// Python's build() do it. Nothing is written (an old file stays) when the
// problem has no critical region, or when the certificate found holes and
// allow_holes is false; the error then says so and ends with
// allow_holes_hint, how this caller's user allows them.
struct WrittenStore {
  BuildResult built;
  index::StoreFileInfo file;
};
index::Result<WrittenStore> build_store(const index::Problem& problem, const std::string& out,
                                        const ExplorerOptions& options,
                                        const CertificateOptions& certificate, bool allow_holes,
                                        const std::string& allow_holes_hint);
index::Result<WrittenStore> build_store(const index::GeneralProblem& problem,
                                        const std::string& out, const ExplorerOptions& options,
                                        const CertificateOptions& certificate, bool allow_holes,
                                        const std::string& allow_holes_hint);

}  // namespace flatmpc::partition
