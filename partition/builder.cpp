#include "flatmpc/partition/builder.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <set>

#include "flatmpc/index/explicit_mpc.hpp"

namespace flatmpc::partition {
namespace {

// base holds the problem (either kind) and no regions.
index::StoreData to_store_data(const index::StoreData& base, const ExploreResult& explored) {
  index::StoreData data = base;
  data.regions.reserve(explored.regions.size());
  for (const BuiltRegion& r : explored.regions) {
    index::StoredRegion s;
    s.active = r.active;
    s.facets = r.facets;
    s.lower = r.lower;
    s.upper = r.upper;
    data.regions.push_back(std::move(s));
  }
  return data;
}

// Certifies coverage, seeding the explorer at every uncovered state and
// walking on, until a pass finds no hole (or nothing new can be seeded).
// Each pass after the first checks only the regions that are new and those
// whose facets had uncovered states. Solution: index::ExplicitMpc for the
// quadcopter, index::ExplicitSolution for the other kinds.
template <class Solution>
index::Status certify(const index::StoreData& base, const CertificateOptions& opt, Explorer* ex,
                      CertificateStats* stats) {
  std::set<std::vector<int>> checked;     // active sets whose facets were checked
  std::vector<std::vector<int>> recheck;  // regions to check again (by active set)
  const long long before = ex->regions();
  const long long adopted_before = ex->stats().adopted;
  for (int round = 1; round <= opt.max_rounds; ++round) {
    if (opt.on_round) opt.on_round(round, ex->regions());
    const auto t0 = std::chrono::steady_clock::now();
    auto mpc = Solution::from_data(to_store_data(base, ex->sorted_result()));
    if (!mpc) return mpc.error();
    const Solution& solution = mpc.value();
    std::vector<int> ids;
    std::map<std::vector<int>, int> id_of;
    for (int id = 0; id < solution.num_regions(); ++id) {
      const auto& active_rows = solution.region(id).active;
      std::vector<int> active(active_rows.begin(), active_rows.end());
      if (!checked.count(active)) ids.push_back(id);
      id_of.emplace(std::move(active), id);
    }
    for (const auto& a : recheck) {
      const auto it = id_of.find(a);
      if (it != id_of.end()) ids.push_back(it->second);
    }
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    if (ids.empty()) break;
    auto rep = certify_coverage(mpc.value(), opt.coverage, ids);
    if (!rep) return rep.error();
    stats->rounds = round;
    stats->facet_points += rep.value().facet_points;
    stats->uncovered = rep.value().uncovered;
    stats->lp_failures = rep.value().lp_failures;
    stats->unknown = rep.value().unknown;
    stats->first_uncovered.clear();
    for (const UncoveredPoint& u : rep.value().uncovered_points) {
      if (static_cast<int>(stats->first_uncovered.size()) >= CertificateStats::kFirstUncovered)
        break;
      stats->first_uncovered.push_back(u.x);
    }
    stats->seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (int id : ids) {
      const auto& active = solution.region(id).active;
      checked.emplace(active.begin(), active.end());
    }
    recheck.clear();
    int seeded = 0;
    for (const UncoveredPoint& u : rep.value().uncovered_points) {
      const auto& active = solution.region(u.region).active;
      recheck.emplace_back(active.begin(), active.end());
      seeded += ex->seed_at(u.x) || ex->adopt_region_at(u.x) || ex->seed_tight_sets_at(u.x) > 0;
    }
    if (rep.value().uncovered == 0 || seeded == 0) break;
    if (auto s = ex->run(); !s) return s;
  }
  stats->regions_added = ex->regions() - before;
  stats->adopted = ex->stats().adopted - adopted_before;
  return index::Ok{};
}

}  // namespace

namespace {

// The builder for a problem of either kind: base holds it (no regions), q
// is its condensed mpQP.
template <class Solution>
index::Result<BuildResult> build_from(const index::StoreData& base, const index::CondensedMpqp& q,
                                      const ExplorerOptions& options,
                                      const CertificateOptions& certificate) {
  auto maps = index::MpqpMaps::create(q);
  if (!maps) return maps.error();
  auto ex = Explorer::create(maps.value(), options);
  if (!ex) return ex.error();
  if (auto s = ex.value().run_from_domain(); !s) return s.error();
  BuildResult out;
  if (certificate.max_rounds > 0) {
    CertificateOptions opt = certificate;
    if (opt.coverage.threads == 0) opt.coverage.threads = options.threads;
    if (auto s = certify<Solution>(base, opt, &ex.value(), &out.certificate); !s) return s.error();
  }
  const ExploreResult explored = ex.value().sorted_result();
  out.data = to_store_data(base, explored);
  out.stats = explored.stats;
  out.min_radius = INFINITY;
  double facets = 0;
  for (const BuiltRegion& r : explored.regions) {
    out.min_radius = std::min(out.min_radius, r.radius);
    out.thinner_than_1e6 += r.radius < 1e-6;
    out.thinner_than_1e4 += r.radius < 1e-4;
    facets += static_cast<double>(r.facets.size());
  }
  if (!out.data.regions.empty()) out.mean_facets = facets / out.data.regions.size();
  return out;
}

}  // namespace

index::Result<BuildResult> build_partition(const index::Problem& problem,
                                           const ExplorerOptions& options,
                                           const CertificateOptions& certificate) {
  index::StoreData base;
  base.problem = problem;
  return build_from<index::ExplicitMpc>(base, index::condense(problem), options, certificate);
}

index::Result<BuildResult> build_partition(const index::GeneralProblem& problem,
                                           const ExplorerOptions& options,
                                           const CertificateOptions& certificate) {
  auto q = index::condensed(problem);
  if (!q) return q.error();
  index::StoreData base;
  base.kind = problem.kind;
  base.general = problem;
  return build_from<index::ExplicitSolution>(base, q.value(), options, certificate);
}

namespace {

// "; the first in no region: x = [a, b, ...], ..." (17 significant digits,
// so that the state can be given back to `eval` or the QP as it is).
std::string first_states(const std::vector<index::ParamVector>& states) {
  if (states.empty()) return "";
  std::string out = "; the first in no region:";
  for (std::size_t i = 0; i < states.size(); ++i) {
    out += i == 0 ? " x = [" : ", [";
    for (Eigen::Index d = 0; d < states[i].size(); ++d) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%s%.17g", d ? "," : "", states[i](d));
      out += buf;
    }
    out += "]";
  }
  return out;
}

}  // namespace

std::string describe_holes(const CertificateStats& c) {
  return "the coverage certificate failed after " + std::to_string(c.rounds) +
         " passes: " + std::to_string(c.uncovered) +
         " feasible states beyond facets are in no region, " + std::to_string(c.lp_failures) +
         " facets could not be probed, " + std::to_string(c.unknown) +
         " points the QP could not decide (iteration limit)" + first_states(c.first_uncovered);
}

namespace {

index::Result<WrittenStore> write_built(index::Result<BuildResult> built, const std::string& out,
                                        bool allow_holes, const std::string& allow_holes_hint) {
  if (!built) return built.error();
  if (built.value().data.regions.empty()) {
    // The configuration's fault (SPEC section 13: an infeasible problem is
    // bad input), so `build` exits 2.
    return index::make_error(index::ErrorCode::kBadConfig,
                             "the problem is infeasible at every parameter of its domain (no "
                             "critical region); nothing written");
  }
  if (!built.value().certificate.certified() && !allow_holes) {
    return index::make_error(index::ErrorCode::kUnsupported,
                             describe_holes(built.value().certificate) + "; nothing written (" +
                                 allow_holes_hint + " writes it anyway)");
  }
  auto written = index::write_store(out, built.value().data);
  if (!written) return written.error();
  return WrittenStore{std::move(built).value(), written.value()};
}

}  // namespace

index::Result<WrittenStore> build_store(const index::Problem& problem, const std::string& out,
                                        const ExplorerOptions& options,
                                        const CertificateOptions& certificate, bool allow_holes,
                                        const std::string& allow_holes_hint) {
  return write_built(build_partition(problem, options, certificate), out, allow_holes,
                     allow_holes_hint);
}

index::Result<WrittenStore> build_store(const index::GeneralProblem& problem,
                                        const std::string& out, const ExplorerOptions& options,
                                        const CertificateOptions& certificate, bool allow_holes,
                                        const std::string& allow_holes_hint) {
  return write_built(build_partition(problem, options, certificate), out, allow_holes,
                     allow_holes_hint);
}

}  // namespace flatmpc::partition
