// The C export's worst case over every state, by construction: every loop
// of the generated point location (codegen/c_runtime.inc) has a fixed limit,
// so the longest path is the walk at its step limit, both detours, the QP
// at its iteration limit, the subsets of the rows tight at a degenerate
// optimum up to kMaxFlips rows from the QP's own, and the nearest-region choice, one after another.
// The limits below are the runtime's (c_export.cpp writes them into the C from here, so the bound
// and the code cannot drift apart); the per-step costs are instruction counts for the STM32F405
// build of scripts/embedded.sh (arm-none-eabi-gcc 12 -O2, float), measured typical costs times a
// margin, checked against the measured counts of every query of that
// script's workload (its adversarial classes included). docs/embedded.md
// says how it is derived.
#pragma once

namespace flatmpc::codegen {

// Loop limits of the runtime.
inline constexpr int kMaxWalk = 64;    // walk steps
inline constexpr int kMaxDetours = 2;  // two-row moves at a shared facet
inline constexpr int kMaxQpIterations = 300;
inline constexpr int kMaxTight = 12;  // tight rows whose subsets are tried
// Rows of the QP's own set flipped, at most, in a subset tried: 794 sets of
// 12 tight rows (every subset, 4,096, made the measured maximum). The
// paper's store needs 4 at one region's centre (double, c_export_test).
inline constexpr int kMaxFlips = 4;
inline constexpr int kNearest = 4;  // nearest regions kept for the loose answer

// Per-step costs in instructions (upper estimates, float build).
struct StepCosts {
  long long region_test = 12000;   // KKT solve (<= 9 rows), refinement, facet scans
  long long find = 1500;           // a mask built and found by binary search
  long long qp_iteration = 20000;  // one Goldfarb-Idnani step (row scan, factorisation)
  long long half_space = 40;       // one supporting half-space of the feasible set
  long long scaled_test = 12000;   // the library-scaled violation of one region
  long long answer = 8000;         // entry checks, u = phi_psi(v), the clipped re-test
};

struct WorstCase {
  long long instructions = 0;
  int depth = 0;              // walk steps and detours on the longest path
  long long kkt_solves = 0;   // KKT solves on it (the QP's factorisations included)
  long long half_spaces = 0;  // rows evaluated on it (the other problem kinds' export)
};

// m constraint rows, nz decisions, at most facet_rows facet rows in a
// region, krows supporting half-spaces; swap_search: the walk tries the
// swaps of every active row where no exception names the region across.
WorstCase worst_case(int m, int nz, int facet_rows, int krows, bool swap_search,
                     const StepCosts& costs = {});

}  // namespace flatmpc::codegen
