// The fixed part of the exported C controller (after the generated tables),
// as raw strings, one file a concept: codegen/c_export.cpp writes the parts
// into flatmpc_controller.c in the order below, each using only those before.
// C99, no heap, no recursion, no mutable globals; everything lives on the
// caller's stack (about 2 KiB for Np = 3 in double).
//
// Method (docs/embedded.md). A region is stored as its active set A and its
// facet row ids. At a state x the KKT system of A in least-distance form,
//   u = -M_A' lam,  (M_A M_A') lam = -d_A(x),  d(x) = w + D x,
// gives the multipliers and the plan; x is in the region when every facet
// row holds: lam_j >= 0 for a facet j in A, M_j u <= d_j for the others (x
// is clipped into X first, so X's rows hold and are not stored). Point
// location walks from the hint (or the seed grid's region) across the most
// violated facet: the region across is the walk's
// exception for that facet, else the one the move rule names (drop j if
// active, else add it), found by binary search in the table of active masks;
// where the walk would go back, the regions two rows away are tried. If the
// walk fails, a region it tried may hold x within FMPC_LOOSE_TOL; else a
// dual active-set solve of the QP names the optimal active set, and it and
// the sets near it are tested. The answer is the region found holding x,
// else the least violated region tried within FMPC_LOOSE_TOL, else, where
// the QP found x infeasible, a region named by the QP relaxed by K's margin
// that holds x (exactly, else within FMPC_LOOSE_TOL), else FMPC_OUTSIDE.

#include "kkt.inc"
#include "regions.inc"
#include "qp.inc"
#include "answer.inc"
#include "feasible.inc"
#include "walk.inc"
#include "start.inc"
#include "locate.inc"
#include "longest_paths.inc"

static const char* const kCRuntimeParts[] = {
    kCRuntimeKkt,  kCRuntimeRegions, kCRuntimeQp,     kCRuntimeAnswer,      kCRuntimeFeasible,
    kCRuntimeWalk, kCRuntimeStart,   kCRuntimeLocate, kCRuntimeLongestPaths};
