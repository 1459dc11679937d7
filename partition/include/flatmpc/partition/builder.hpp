// `flatmpc build`: configuration -> condensed mpQP -> explored regions ->
// store data (regions sorted by active set: deterministic).
#pragma once

#include "flatmpc/index/store.hpp"
#include "flatmpc/partition/explorer.hpp"

namespace flatmpc::partition {

struct BuildResult {
  index::StoreData data;
  ExploreStats stats;
  double min_radius = 0.0;         // smallest Chebyshev radius among the regions
  double mean_facets = 0.0;        // facets per region
  long long thinner_than_1e6 = 0;  // regions with Chebyshev radius below 1e-6
  long long thinner_than_1e4 = 0;  // and below 1e-4
};

index::Result<BuildResult> build_partition(const index::Problem& problem,
                                           const ExplorerOptions& options);

}  // namespace flatmpc::partition
