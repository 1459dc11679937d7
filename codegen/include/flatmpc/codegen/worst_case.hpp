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
// A query's allowance by default, in instructions as the bound counts them
// (session 24): the stated bound, where the loop limits alone allow
// 6,976,580 on the paper's store. Counted so on the host at every query of
// scripts/embedded.sh's workload (float, session 35: tests by their active
// rows at 5,200 and 1,450 a row, steering tests at 3,100 and 550 a row and
// the rest of a test only where one refines, a find 1,250, a QP iteration
// 3,800, a scaled test 20,800, the loose answer scaling its regions at the
// KKT points their tests left, the QP relaxed by K's margin, a walk with no
// detour left stopping at a region it has tested, the start beside x's
// tree in heap order, float's refinement against d exact), the hardest
// region centre the export answers takes 232,830 and the hardest facet
// point 346,080 (481,830 in session 34, 496,780 in session 33, 611,530 in
// session 31, 732,430 in session 30, 930,330 in session 29); no state is
// called outside that the library holds; double's hardest answer takes
// 350,030 (374,130 in session 34). 500,000 (3.0 ms at 168 MHz; 700,000 in
// session 34, 820,000 in session 31, 1,000,000 in session 30, 1,250,000 in
// session 29, 1,500,000 in session 28, 2,200,000 in session 27, 2,400,000
// before) changes none of the 42,550 answers in either precision (nor does
// 400,000 in float), has two fifths more than float's hardest facet point
// and double's hardest answer take, more than twice what the hardest
// region centre needs (c_export_test halves it), and pays for a walk at
// its limit of 32 steering tests at their most.
inline constexpr long long kMaxInstructions = 500000;

// Per-step costs in instructions, float build: the most each step took on
// the board in scripts/embedded.sh's build with step marks, with about half
// as much again. That build times every step at every query of its
// workload (the adversarial classes included) and, since session 25, once
// more on its longest path at every region's centre and facet point
// (fmpc_longest_paths: d(x) formed afresh, the steering test's second
// scan, the answer at huge yaws); it also times every span between two
// payments from a query's allowance, glue included, against the amount
// that paid for it. scripts/embedded.sh fails when a step or a span
// exceeds its cost. Session 25's maxima: a region test 11,535, a find 423,
// a walk's move 696, a scaled test 16,898, a QP iteration 7,422 (a step
// and the scan after it, timed whole since session 24), a segment pass
// 10,303 (counted as a region test until session 29), K's 282 half-spaces 7,363, the answer
// 1,208 (5,101 at a yaw of 3e38 before the float export reduced the yaw
// itself), the start beside x 393; the fullest span 7,482 of the 11,000
// paid for a QP iteration. Session 28: a find's span (the set built, its
// find, the search's own glue) at most 809, so a find counts 1,250.
struct StepCosts {
  // KKT solve (<= 9 rows), refinement, facet scans: 18,000 until session 31
  // (11,535 measured in session 25; 9,488 by rows, 9,446 as a test, in 31),
  // 14,600 until session 35 (11,958 by rows with d exact where the
  // refinement and the slacks near 0 read it), 18,250 until session 36
  // (test_cost below).
  long long region_test = 18450;
  // A region test by its active rows (test_cost, session 28): the hub's
  // (no active row: its stored rows a x + b), else a KKT test's base and
  // its share per row, never more than region_test. Measured maxima on the
  // board, 0 to 9 rows: 2,167, 4,732, 5,357, 6,083, 7,357, 8,202, 8,143,
  // 8,994, 9,875, 11,529; counted 3,500, 7,300, 8,600, ..., 17,700. Session
  // 31 (M's rows written out, the loops unrolled): 2,167, 3,732, 4,214,
  // 4,940, 6,059, 6,536, 6,875, 7,625, 8,381, 9,488 at most, counted 3,500,
  // 5,800, 6,900, ..., 14,600 (at least half as much again each). Session
  // 35 (float's refinement and its slacks near 0 against d exact): 2,167,
  // 4,422, 4,803, 6,053, 7,018, 8,149, 8,512, 10,107, 10,643, 11,958,
  // counted 3,500, 6,650, 8,100, ..., 18,250 (base 5,200 and 1,450 a row).
  // Session 36: 4,970, 5,327, ..., 12,327, but what runs after a steering
  // test pays the rest of its count (the refinement, the facets read
  // again, up to the next payment) took 3,042 of the 2,730 a 1-row test's
  // rest came to, and 0.86 to 0.92 of it at 2 to 5 rows: counted 7,650,
  // 9,000, ..., 18,450 (base 6,300 and 1,350 a row), so that the rest is
  // 2,900 and 830 a row, a quarter more than those spans at least.
  long long hub_test = 3500;
  long long test_base = 6300;
  long long test_per_row = 1350;
  // A steering test (a walk step's, a detour's, the QP's start) by its
  // active rows, up to its decision to refine (session 35; steer_cost):
  // paid before the test, and the rest of test_cost only where it goes on
  // to refine, so that a walk step that leaves its region pays for what
  // it ran. Measured maxima, 1 to 9 rows: 2,375, 2,601, 2,815, 3,381,
  // 3,738, 3,821, 4,149, 4,607, 5,303; counted 3,650, 4,200, ..., 8,050
  // (the hub's, no row, as its test). Session 36 (the scan keeps the
  // facets it finds violated, for the walk's move that flips them all):
  // 2,607, 2,732, 2,940, 3,512, 3,863, 3,934, 4,250, 4,696, 5,387, and the
  // span from a 1-row steering test's payment to the next 3,649 of its
  // 3,650; counted 3,920, 4,440, ..., 8,080.
  long long steer_base = 3400;
  long long steer_per_row = 520;
  long long find = 1250;  // a mask built and found by binary search
  // One Goldfarb-Idnani step and the row scan after it. 11,000 until
  // session 30, when each step formed the working rows' factor again and
  // the scan looped over M's sparse rows (measured 7,422 in session 25);
  // with the factor updated and the scan written out, 2,905 at most (4,500
  // counted); with its solves unrolled and M's rows written out, 2,494 (its
  // span 2,678) in session 31.
  long long qp_iteration = 3800;
  long long half_space = 40;  // one supporting half-space of the feasible set
  // The library-scaled violation of one region: 24,000 until session 31
  // (16,898 measured in session 25; 13,815 with M_j M_A' read once, its sums
  // unrolled, in session 31).
  long long scaled_test = 20800;
  long long answer = 4000;     // entry checks, u = phi_psi(v)
  long long near_seed = 1500;  // the start beside x: quantization, one k-d descent
  // The refinement of a KKT point a walk step's test left unrefined, for the
  // loose answer (session 31: it tested the region again): 4,700 until
  // session 35, when d exact for its active rows took it to 4,369.
  long long refine = 6600;
  // A stored region (one float cannot factor) tested by its stored rows,
  // each a two-fold product, no KKT solve (session 36: until then it was
  // counted as a KKT test of its 9 active rows, 18,250). Measured at most
  // 2,268 on the board, counted half as much again.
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
