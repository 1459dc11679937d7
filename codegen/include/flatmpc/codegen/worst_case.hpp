// The C export's worst case over every state, by construction: every loop
// of the generated point location (codegen/runtime/) has a fixed limit,
// so the longest path is the walk at its step limit, its detour, the QP at
// its iteration limit, the subsets of the rows tight at a degenerate optimum
// up to kMaxFlips rows from the QP's own, the nearest-region choice, and the
// QP relaxed by K's margin with its own subset search, one after another.
// The limits below are the runtime's (c_export.cpp writes them into the C from here, so the bound
// and the code cannot drift apart); the per-step costs are instruction counts for the STM32F405
// build of scripts/embedded.sh (arm-none-eabi-gcc 12 -O2, float), measured maxima with a margin,
// checked on the board against every step of that script's workload, each step's longest path
// at every region it names, and every span between two payments (StepCosts). docs/embedded.md
// says how it is derived.
#pragma once

#include <string>
#include <vector>

namespace flatmpc::codegen {

// Loop limits of the runtime.
// Walk steps: a walk that loops stops at once (fmpc_walk). 48 until session
// 32 (64 until session 18, when the longest of scripts/embedded.sh's walks
// took 44): with 32, every answer and every count of its 42,550 queries is
// the same as with 48, in float and in double, so none walks further, and
// a default allowance pays for a walk of 32 tests at their most.
inline constexpr int kMaxWalk = 32;
// Two-row moves at a shared facet: with none the constrained class's
// maximum doubled (44,463 -> 96,515 instructions, over the 50,000 the
// sampled classes meet); a second one (until session 18) only lengthened
// the walks that fail (facet maximum 1,323,538 with two, 1,223,993 with one).
inline constexpr int kMaxDetours = 1;
// Dual QP iterations (300 until session 23). At every query of
// scripts/embedded.sh's workload on the paper's store (its 40,250
// adversarial states included) the generated C takes at most 30 in double
// and 38 in float; a solve still running at 100 has not answered, and goes
// the infeasible way, as one at the limit always did.
inline constexpr int kMaxQpIterations = 100;
inline constexpr int kMaxTight = 12;  // tight rows whose subsets are tried
// Rows of the QP's own set flipped, at most, in a subset tried: 299 sets of
// 12 tight rows (every subset, 4,096, made the measured maximum). 3 give the
// library's answer at every region's centre of the paper's store (double,
// c_export_test; in session 23, without the loose answers, 4 were needed and
// the walk along a segment, since replaced, found the rest).
inline constexpr int kMaxFlips = 3;
// KKT tests among the subset search's sets, at most: of the up to 299 sets
// it builds, each costs a find and only the stored ones a test. At every
// query of scripts/embedded.sh's workload at most 55 are tested in float
// and 20 in double (session 23: the bound counted 299 tests).
inline constexpr int kMaxSubsetTests = 96;
// Regions tested in one detour, at most, of the sets two rows away across
// the facet (up to the region's facets plus nz): the workload's most is 16.
inline constexpr int kMaxDetourTests = 32;
inline constexpr int kNearest = 4;  // nearest regions kept for the loose answer
// The stored regions' boxes (float: the regions float cannot factor) are
// scanned for a find's worth each this many (8 box checks take about 300
// instructions of a find's 1,500); a stored region whose box holds x is
// then tested, a test's worth. The scan runs once a query at most: after a
// failed walk, or else after any other region is found (a stored region
// holding x answers it, session 27; session 28 dropped the second scan
// that repeated the first, to the same end, after a failed walk).
inline constexpr int kStoredBoxesPerFind = 8;
// A query's allowance by default, in instructions as the bound counts them:
// the stated bound, where the loop limits alone allow 6,948,680 on the
// paper's store. Counted on the host at every query of scripts/embedded.sh's
// workload (session 37), the hardest region centre the float export answers
// takes 103,850 and the hardest facet point 356,860; double's hardest answer
// 353,860. 500,000 (3.0 ms at 168 MHz) changes none of the 42,550 answers in
// either precision, has two fifths more than the hardest of them, more than
// twice what the hardest centre needs (c_export_test halves it), and pays for
// a walk at its limit of 32 steering tests at their most. docs/embedded.md,
// "The default allowance, and what a smaller one costs"; every earlier value
// and why it changed: docs/embedded-history.md.
inline constexpr long long kMaxInstructions = 500000;

// Per-step costs in instructions, float build: the most each step took on
// the board (scripts/embedded.sh's build with step marks, at every query of
// its workload and on each step's longest path at every region's centre and
// facet point, fmpc_longest_paths), with about half as much again.
// scripts/embedded.sh fails when a step, or a span between two payments
// from a query's allowance, exceeds what it was counted. The maxima quoted
// are session 37's final build (session 36's code; a build moves them by a
// few tens); docs/embedded.md, "The cost of each step, measured on the
// board", has them all, docs/embedded-history.md how each cost came to be.
struct StepCosts {
  // A KKT test at most (9 active rows: 12,178 measured; test_cost below).
  long long region_test = 18450;
  // A test by its active rows (test_cost): the hub's (no active row: its
  // stored rows a x + b; 2,173), else test_base and test_per_row a row,
  // never more than region_test. Measured 5,083 to 12,178 for 1 to 9 rows.
  // What runs after a steering test pays the rest of its count (the
  // refinement, the facets read again, up to the next payment), so the
  // rest (2,900 and 830 a row) is kept a quarter over those spans at least
  // (a 1-row test's rest once fell 312 short on the board, session 36).
  long long hub_test = 3500;
  long long test_base = 6300;
  long long test_per_row = 1350;
  // A steering test (a walk step's, a detour's, the QP's start) by its
  // active rows, up to its decision to refine (steer_cost): paid before the
  // test, the rest of test_cost only where it goes on to refine. Measured
  // 2,613 to 5,393 for 1 to 9 rows (the hub's, no row, as its test).
  long long steer_base = 3400;
  long long steer_per_row = 520;
  long long find = 1250;  // a mask built and found by binary search (423)
  // One Goldfarb-Idnani step and the row scan after it, timed whole (2,625).
  long long qp_iteration = 3800;
  // One supporting half-space of the feasible set (all 282: 8,208, counted
  // 11,280, 1.37 times).
  long long half_space = 40;
  // The library-scaled violation of one region, with its first move's gains
  // (16,303: 1.28 times).
  long long scaled_test = 20800;
  // Entry checks and u = phi_psi(v) at any finite yaw (994; 4,000 until
  // session 37, from before the export reduced the yaw itself, when a yaw
  // of 3e38 took 5,101).
  long long answer = 1500;
  // The start beside x: quantization, the occupancy bit, one k-d descent
  // (577; 1,500 until session 37).
  long long near_seed = 900;
  // The refinement of a KKT point a walk step's test left unrefined, for the
  // loose answer (4,369).
  long long refine = 6600;
  // A stored region (one float cannot factor) tested by its stored rows,
  // each a two-fold product, no KKT solve (2,268).
  long long stored_test = 3450;
};

// What a test of a region with rows active rows costs (at most
// region_test, which the bound counts for every test).
long long test_cost(const StepCosts& costs, int rows);
// What a steering test of such a region costs before it refines (at most
// test_cost).
long long steer_cost(const StepCosts& costs, int rows);

struct StepLimit {
  std::string name;
  long long instructions;
};
std::vector<StepLimit> step_limits(int nz, int krows, bool swap_search,
                                   const StepCosts& costs = {});

struct WorstCase {
  // The stated bound: the longest path the loop limits allow, or the
  // allowance a query is given (the export's max_instructions) when that is
  // less. Each search pays every step's cost before it takes it (the
  // runtime's fmpc_spend), so neither is ever exceeded.
  long long instructions = 0;
  long long by_limits = 0;    // the longest path the loop limits allow
  int depth = 0;              // walk steps and detours on the longest path
  long long kkt_solves = 0;   // KKT solves on it (the QP's factorisations included)
  long long half_spaces = 0;  // rows evaluated on it (the other problem kinds' export)
};

// What every query pays outside its allowance: the start beside x and the
// answer (with the entry checks).
long long always_paid(const StepCosts& costs = {});

// m constraint rows, nz decisions, at most facet_rows facet rows in a
// region, krows supporting half-spaces; swap_search: the walk tries the
// swaps of every active row where no exception names the region across;
// max_instructions: a query's allowance (0: none but the limits), at least
// always_paid(); stored: the regions the float export stores because float
// cannot factor them, their boxes scanned (a find's worth each
// kStoredBoxesPerFind) and each whose box holds x tested, once a query:
// after a failed walk, or else after another region is found.
WorstCase worst_case(int m, int nz, int facet_rows, int krows, bool swap_search,
                     const StepCosts& costs = {}, long long max_instructions = 0, int stored = 0);

}  // namespace flatmpc::codegen
