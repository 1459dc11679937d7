// The explicit law as self-contained C for a flight controller (SPEC
// section 3, `flatmpc export`): flatmpc_controller.h and flatmpc_controller.c,
// C99 with <math.h> and <stdint.h> only, tables static const, no heap, no
// recursion, reentrant. The method and its footprint: docs/embedded.md.
#pragma once

#include <string>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::codegen {

enum class Precision { kFloat, kDouble };

struct CExport {
  std::string header;  // flatmpc_controller.h
  std::string source;  // flatmpc_controller.c
};

// Fails when the store does not fit the tables' types (more than 255
// constraint rows or decisions).
index::Result<CExport> export_c(const index::ExplicitMpc& mpc, Precision precision,
                                const std::string& store_name);

// Writes DIR/flatmpc_controller.{h,c} (each atomically); creates DIR.
index::Status write_c_export(const CExport& code, const std::string& dir);

}  // namespace flatmpc::codegen
