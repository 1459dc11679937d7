// `flatmpc build`: configuration -> condensed mpQP -> explored regions ->
// store data (regions sorted by active set: deterministic).
#pragma once

#include "flatmpc/index/store.hpp"
#include "flatmpc/partition/explorer.hpp"

namespace flatmpc::partition {

struct BuildResult {
  index::StoreData data;
  ExploreStats stats;
  double min_radius = 0.0;   // smallest Chebyshev radius among the regions
  double mean_facets = 0.0;  // facets per region
};

index::Result<BuildResult> build_partition(const index::Problem& problem,
                                           const ExplorerOptions& options);

}  // namespace flatmpc::partition
