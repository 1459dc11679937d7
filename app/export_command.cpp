#include <cstdio>
#include <nlohmann/json.hpp>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/codegen/c_export.hpp"
#include "flatmpc/codegen/c_solve_export.hpp"
#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::app {

namespace {

codegen::Precision precision_of(const ExportArgs& a) {
  return a.precision == "double" ? codegen::Precision::kDouble : codegen::Precision::kFloat;
}

// `export --json`'s summary, every kind's fields (SPEC section 9): the
// footprint, the worst case by construction, regions and precision.
nlohmann::ordered_json summary(const codegen::CExport& c, int regions, const ExportArgs& a) {
  return {{"flash_bytes", c.flash_estimate},
          {"ram_bytes", c.ram_estimate},
          {"worst_case",
           {{"instructions", c.worst_case.instructions},
            {"depth", c.worst_case.depth},
            {"kkt_solves", c.worst_case.kkt_solves}}},
          {"regions", regions},
          {"precision", a.precision}};
}

// An mpqp or lti store: fmpc_solve (codegen/c_solve_export.hpp).
int export_solution(const ExportArgs& a) {
  if (a.max_instructions >= 0)
    return fail("export",
                "--max-instructions is for the quadcopter's export: fmpc_solve's cost is fixed "
                "by its half-spaces (worst_case.half_spaces)");
  auto s = index::ExplicitSolution::load(a.store);
  if (!s) return fail("export", s.error().message);
  auto code = codegen::export_solution_c(s.value(), precision_of(a), a.store);
  if (!code) return fail("export", code.error().message);
  const codegen::CExport& c = code.value();
  if (auto w = codegen::write_c_export(c, a.out); !w) return fail("export", w.error().message);
  if (a.json) {
    nlohmann::ordered_json j = summary(c, s.value().num_regions(), a);
    j["worst_case"]["half_spaces"] = c.worst_case.half_spaces;
    j["kind"] = index::to_string(s.value().problem().kind);
    std::printf("%s\n", j.dump().c_str());
    return kExitOk;
  }
  std::printf(
      "wrote %s/flatmpc_controller.h and %s/flatmpc_controller.c (%s, %d regions, fmpc_solve); "
      "about %zu KiB of flash; worst case over every parameter: %lld half-spaces, about %lld "
      "instructions on a Cortex-M4F\n",
      a.out.c_str(), a.out.c_str(), a.precision.c_str(), s.value().num_regions(),
      c.flash_estimate / 1024, c.worst_case.half_spaces, c.worst_case.instructions);
  return kExitOk;
}

}  // namespace

int run_export(const ExportArgs& a) {
  if (index::peek_store_kind(a.store) != index::ProblemKind::kQuadcopter) return export_solution(a);
  auto mpc = index::ExplicitMpc::load(a.store);
  if (!mpc) return fail("export", mpc.error().message);
  codegen::ExportOptions options;
  options.flash_budget = static_cast<std::size_t>(a.flash_budget_kib) * 1024;
  if (a.max_instructions >= 0) options.max_instructions = a.max_instructions;
  auto code = codegen::export_c(mpc.value(), precision_of(a), a.store, options);
  if (!code) return fail("export", code.error().message);
  const codegen::CExport& c = code.value();
  if (c.flash_estimate > options.flash_budget)
    std::fprintf(stderr,
                 "export: warning: the tables need about %zu KiB of flash, over the budget of "
                 "%d KiB, even without the walk's exceptions\n",
                 c.flash_estimate / 1024, a.flash_budget_kib);
  if (auto s = codegen::write_c_export(code.value(), a.out); !s)
    return fail("export", s.error().message);
  if (a.json) {
    nlohmann::ordered_json j = summary(c, mpc.value().num_regions(), a);
    j["worst_case"]["by_limits"] = c.worst_case.by_limits;
    // What every query pays outside its allowance (FMPC_COST_ALWAYS).
    j["worst_case"]["always_paid"] = codegen::always_paid();
    // Whose step costs the bound counts: the float build's, timed on the
    // board by scripts/embedded.sh. A double build is not run there (the
    // Cortex-M4 emulates double in software), so its figure is in the float
    // build's units, not a measured bound of its own.
    j["worst_case"]["costs_timed_for"] = "float, STM32F405 -O2";
    // The regions float cannot factor, stored with their rows (float only).
    j["stored_regions"] = c.stored_regions.size();
    j["walk_exceptions"] = c.exceptions;
    j["walk_exceptions_left_out"] = c.exceptions_left_out;
    // The costs the bound counts for each step, in the runtime's order of
    // its step marks (scripts/embedded.sh checks the board against them).
    nlohmann::ordered_json steps = nlohmann::ordered_json::object();
    for (const codegen::StepLimit& s : c.step_costs) steps[s.name] = s.instructions;
    j["step_costs"] = steps;
    std::printf("%s\n", j.dump().c_str());
    return kExitOk;
  }
  std::printf(
      "wrote %s/flatmpc_controller.h and %s/flatmpc_controller.c (%s, %zu regions, %zu + %zu bytes "
      "of C; about %zu KiB of flash; %d walk exceptions, %d left out for the budget)\n",
      a.out.c_str(), a.out.c_str(), a.precision.c_str(), mpc.value().regions().size(),
      c.header.size(), c.source.size(), c.flash_estimate / 1024, c.exceptions,
      c.exceptions_left_out);
  std::printf(
      "worst case over every state (STM32F405, float build): at most %lld instructions (the loop "
      "limits allow %lld), %d walk steps, %lld KKT solves%s\n",
      c.worst_case.instructions, c.worst_case.by_limits, c.worst_case.depth,
      c.worst_case.kkt_solves,
      a.precision == "double"
          ? "; counted at the float build's step costs: this double build is not timed"
          : "");
  return kExitOk;
}

}  // namespace flatmpc::app
