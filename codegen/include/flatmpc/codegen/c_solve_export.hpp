// The explicit solution of a problem of kind mpqp or lti (SPEC section 13)
// as self-contained C99: flatmpc_controller.h and .c with
//
//   int fmpc_solve(const fmpc_real theta[FMPC_NTHETA], fmpc_real out[FMPC_NOUT]);
//
// returning FMPC_OK (out = the answer's entries of z*(theta)), FMPC_OUTSIDE
// or FMPC_INVALID (a non-finite entry); out is left untouched unless OK.
// The guarantees of the quadcopter's export: <math.h> and <stdint.h> only,
// tables static const, no heap, no recursion, no mutable globals, reentrant.
// Point location as ExplicitSolution's: a walk of at most kMaxSolveWalk
// regions from the region at the domain's centre, then a scan of every
// region (least violated within the tolerance), so the cost has a bound by
// construction: worst_case.half_spaces rows of FMPC_NTHETA + 1 terms.
#pragma once

#include <string>

#include "flatmpc/codegen/c_export.hpp"
#include "flatmpc/index/explicit_solution.hpp"

namespace flatmpc::codegen {

inline constexpr int kMaxSolveWalk = 64;

// Fails when the store does not fit the tables' types (more than 2^31 rows).
index::Result<CExport> export_solution_c(const index::ExplicitSolution& solution,
                                         Precision precision, const std::string& store_name);

}  // namespace flatmpc::codegen
