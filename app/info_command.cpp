#include <chrono>
#include <cstdio>
#include <iostream>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/api/store_json.hpp"
#include "flatmpc/index/checksum_text.hpp"
#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/explicit_solution.hpp"

namespace flatmpc::app {
namespace {

// A store of kind mpqp or lti.
int general_info(const InfoArgs& a) {
  auto loaded = index::ExplicitSolution::load(a.store);
  if (!loaded) return fail("info", loaded.error().message);
  const index::ExplicitSolution& s = loaded.value();
  if (a.json) {
    std::cout << api::store_to_json(s).dump() << '\n';
    return kExitOk;
  }
  double facets = 0;
  for (const auto& r : s.regions()) facets += static_cast<double>(r.facets.size());
  std::printf("store       %s (format %u, %llu bytes, checksum %s)\n", a.store.c_str(),
              s.file_info().version, static_cast<unsigned long long>(s.file_info().bytes),
              index::checksum_text(s.file_info().checksum).c_str());
  std::printf(
      "problem     %s, kind %s: %d parameters, %d variables (%d in the answer), %d "
      "constraint rows\n",
      s.problem().name.c_str(), index::to_string(s.problem().kind), s.num_parameters(),
      s.mpqp().num_decisions(), s.num_outputs(), s.mpqp().num_constraints());
  std::printf("regions     %d (%.1f facets each on average)\n", s.num_regions(),
              s.num_regions() ? facets / s.num_regions() : 0.0);
  return kExitOk;
}

}  // namespace

int run_info(const InfoArgs& a) {
  if (index::peek_store_kind(a.store) != index::ProblemKind::kQuadcopter) return general_info(a);
  const auto t0 = std::chrono::steady_clock::now();
  auto mpc = index::ExplicitMpc::load(a.store);
  if (!mpc) return fail("info", mpc.error().message);
  const double load_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const index::ExplicitMpc& m = mpc.value();
  if (a.json) {
    std::cout << api::store_to_json(m).dump() << '\n';
    return kExitOk;
  }
  const index::Problem& p = m.problem();
  double facets = 0;
  for (const auto& r : m.regions()) facets += static_cast<double>(r.facets.size());
  std::printf("store       %s (format %u, %llu bytes, checksum %s)\n", a.store.c_str(),
              m.file_info().version, static_cast<unsigned long long>(m.file_info().bytes),
              index::checksum_text(m.file_info().checksum).c_str());
  std::printf(
      "problem     %s: Ts %.3g s, g %.4g m/s^2, Tmax %.6g m/s^2, eps_max %.4g rad (%.2f deg)\n",
      p.name.c_str(), p.model.Ts, p.model.g, p.model.Tmax, p.model.eps_max,
      p.model.eps_max * 57.29577951308232);
  std::printf(
      "mpc         Np %d, %d decisions, %d constraints, terminal cost %s, terminal set %d rows\n",
      p.mpc.Np, m.mpqp().num_decisions(), m.mpqp().num_constraints(),
      p.mpc.terminal_cost == index::TerminalCost::kRiccati ? "riccati" : "none",
      p.mpc.terminal_set.rows());
  std::printf("S_v         s1 %d, s2 %d: %d vertices, %d facets\n", p.sv.s1, p.sv.s2,
              static_cast<int>(p.sv.vertices.rows()), p.sv.facets.rows());
  std::printf("regions     %zu (%.1f facets each on average)\n", m.regions().size(),
              m.regions().empty() ? 0.0 : facets / m.regions().size());
  std::printf("laws        %d distinct plans (and costs), %d distinct first moves v0\n",
              m.distinct_plans(), m.distinct_first_moves());
  std::printf("loaded in  %.0f ms (laws and half-spaces rebuilt from the active sets)\n", load_ms);
  return kExitOk;
}

}  // namespace flatmpc::app
