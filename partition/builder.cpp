#include "flatmpc/partition/builder.hpp"

#include <algorithm>

namespace flatmpc::partition {

index::Result<BuildResult> build_partition(const index::Problem& problem,
                                           const ExplorerOptions& options) {
  auto maps = index::MpqpMaps::create(index::condense(problem));
  if (!maps) return maps.error();
  auto explored = explore(maps.value(), options);
  if (!explored) return explored.error();
  BuildResult out;
  out.data.problem = problem;
  out.stats = explored.value().stats;
  out.min_radius = INFINITY;
  double facets = 0;
  for (BuiltRegion& r : explored.value().regions) {
    out.min_radius = std::min(out.min_radius, r.radius);
    out.thinner_than_1e6 += r.radius < 1e-6;
    out.thinner_than_1e4 += r.radius < 1e-4;
    facets += static_cast<double>(r.facets.size());
    index::StoredRegion s;
    s.active = std::move(r.active);
    s.facets = std::move(r.facets);
    s.lower = r.lower;
    s.upper = r.upper;
    out.data.regions.push_back(std::move(s));
  }
  if (!out.data.regions.empty()) out.mean_facets = facets / out.data.regions.size();
  return out;
}

}  // namespace flatmpc::partition
