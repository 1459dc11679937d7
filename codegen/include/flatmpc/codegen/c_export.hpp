// The explicit law as self-contained C for a flight controller (SPEC
// section 3, `flatmpc export`): flatmpc_controller.h and flatmpc_controller.c,
// C99 with <math.h> and <stdint.h> only, tables static const, no heap, no
// recursion, reentrant. The method and its footprint: docs/embedded.md.
#pragma once

#include <cstddef>
#include <string>

#include "flatmpc/codegen/worst_case.hpp"
#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::codegen {

enum class Precision { kFloat, kDouble };

struct ExportOptions {
  // Flash for the controller (tables and code). The walk's exception table
  // is included, whole or its essential part, only as far as it fits; the
  // tables without it are written whatever their size (flash_estimate says).
  std::size_t flash_budget = 768 * 1024;
  // The most instructions a query may take, as the stated bound counts them
  // (worst_case.hpp): each search pays a step's cost before taking it, and
  // a query that would need more stops there, the not-found way
  // (FMPC_OUTSIDE). 0: no allowance but the loop limits. At least
  // always_paid(); above 2^31 - 1 (the runtime counts in 32 bits), that.
  long long max_instructions = kMaxInstructions;
};

struct CExport {
  std::string header;              // flatmpc_controller.h
  std::string source;              // flatmpc_controller.c
  std::size_t flash_estimate = 0;  // tables + 16 KiB of code
  // Stack of the deepest call chain (the frames' KKT states and right-hand
  // sides, plus 1 KiB of frames and spills); the controller has no data.
  std::size_t ram_estimate = 0;
  int exceptions = 0;           // walk exceptions included
  int exceptions_left_out = 0;  // ... and left out for the budget
  bool swap_search = false;     // the C searches swaps where no exception says
  // The regions whose rows and law are stored, centred, because float cannot
  // factor their active sets (float exports only; docs/embedded.md).
  std::vector<int> stored_regions;
  WorstCase worst_case;               // over every state (worst_case.hpp), in the header too
  std::vector<StepLimit> step_costs;  // the per-step costs it counts (step_limits)
};

// Fails when the store does not fit the tables' types (more than 255
// constraint rows or decisions, more than 65,535 regions).
index::Result<CExport> export_c(const index::ExplicitMpc& mpc, Precision precision,
                                const std::string& store_name, const ExportOptions& options = {});

// Writes DIR/flatmpc_controller.{h,c} (each atomically); creates DIR.
index::Status write_c_export(const CExport& code, const std::string& dir);

}  // namespace flatmpc::codegen
