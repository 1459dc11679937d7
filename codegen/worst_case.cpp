#include "flatmpc/codegen/worst_case.hpp"

#include <algorithm>
#include <string>

namespace flatmpc::codegen {
namespace {

// The walk's move across a facet: one find, or with the swap search one per
// active row and one more.
long long move_cost(const StepCosts& costs, int nz, bool swap_search) {
  return costs.find * (swap_search ? nz + 1 : 1);
}

}  // namespace

long long test_cost(const StepCosts& costs, int rows) {
  if (rows == 0) return costs.hub_test;
  return std::min(costs.region_test, costs.test_base + costs.test_per_row * rows);
}

long long steer_cost(const StepCosts& costs, int rows) {
  if (rows == 0) return costs.hub_test;
  return std::min(test_cost(costs, rows), costs.steer_base + costs.steer_per_row * rows);
}

std::vector<StepLimit> step_limits(int nz, int krows, bool swap_search, const StepCosts& costs) {
  std::vector<StepLimit> steps = {{"test", costs.region_test},
                                  {"find", costs.find},
                                  {"move", move_cost(costs, nz, swap_search)},
                                  {"scaled", costs.scaled_test},
                                  {"qp_iteration", costs.qp_iteration},
                                  {"k_rows", krows * costs.half_space},
                                  {"answer", costs.answer},
                                  {"near_seed", costs.near_seed},
                                  {"refine", costs.refine},
                                  {"stored_test", costs.stored_test}};
  for (int k = 0; k <= nz; ++k)
    steps.push_back({"test_rows_" + std::to_string(k), test_cost(costs, k)});
  for (int k = 0; k <= nz; ++k)
    steps.push_back({"steer_rows_" + std::to_string(k), steer_cost(costs, k)});
  return steps;
}

long long always_paid(const StepCosts& costs) {
  return costs.near_seed + costs.answer;
}

WorstCase worst_case(int m, int nz, int facet_rows, int krows, bool swap_search,
                     const StepCosts& costs, long long max_instructions, int stored) {
  // A walk step: its test, the set with every violated facet flipped found
  // (session 36), and where that is no region the move rule's.
  const long long step = costs.region_test + costs.find + move_cost(costs, nz, swap_search);
  // A detour builds the sets two rows away across a facet, one per other
  // facet or active row, and tests at most kMaxDetourTests of them.
  const long long detour_sets = static_cast<long long>(facet_rows) + nz;
  const long long detour_tests = std::min<long long>(detour_sets, kMaxDetourTests);
  // After the QP: the subsets of the tight rows at most kMaxFlips rows from
  // the QP's own set (optimal), or the set it ended on with each row added
  // (infeasible), whichever is longer.
  const int tight = std::min(kMaxTight, m);
  long long subsets = 0, choose = 1;  // choose = C(tight, f)
  for (int f = 0; f <= std::min(kMaxFlips, tight); ++f) {
    subsets += choose;
    choose = choose * (tight - f) / (f + 1);
  }
  // Each set built is a find; at most kMaxSubsetTests found are tested.
  const long long subset_tests = std::min<long long>(subsets, kMaxSubsetTests);
  // The optimal way first scans the m rows for the tight ones (paid as a
  // QP iteration: a step and that very scan).
  const long long subset_search =
      costs.qp_iteration + subsets * costs.find + subset_tests * costs.region_test;
  const long long after_qp_cost =
      std::max(subset_search, (m + 1LL) * (costs.find + costs.region_test));
  const long long after_qp_solves = std::max(subset_tests, m + 1LL);
  // The QP's start (session 19): the least violated region tried solved at
  // x, then at most nz rows leaving, each a solve.
  const long long qp_start = 1LL + nz;
  // The loose answer, tried twice (session 21: once before the QP, from the
  // walk's regions; once after the subset search), and once more after the
  // QP relaxed by K's margin (below): each of the kNearest
  // regions kept scaled, at its KKT point kept from its test (session 31),
  // which is refined first where a walk step left it unrefined: once a
  // region, and only the walk's regions (kept before the first) are.
  const long long loose_refines = kNearest;
  // The dual QP: its first scan, then at most kMaxQpIterations iterations
  // (a step and the scan after it); in double, where its optimum answers,
  // one test's worth for refining it. Where it proves x infeasible, the QP
  // relaxed by K's margin (session 32): as many iterations again, cold, and
  // a subset search at its optimum.
  const long long qp_iterations = kMaxQpIterations + 1LL;
  // In float one more, at the walk's first turn back (session 33), of a
  // region kept, so refined at most once with them; and where the QP
  // relaxed by K's margin names no region holding x exactly, the loose
  // answer a third time (session 34).
  const long long loose_scaled = 3LL * kNearest + 1;
  // The stored regions, once a query (after a failed walk, or else after
  // another region is found): their boxes scanned and each tested.
  const long long stored_scan =
      (stored + kStoredBoxesPerFind - 1LL) / kStoredBoxesPerFind * costs.find +
      static_cast<long long>(stored) * costs.stored_test;
  WorstCase w;
  w.depth = kMaxWalk + kMaxDetours;
  w.kkt_solves = kMaxWalk + kMaxDetours * detour_tests + qp_start + 2 * qp_iterations +
                 after_qp_solves + subset_tests + loose_refines + loose_scaled + stored + 3;
  w.by_limits = kMaxWalk * step +
                kMaxDetours * (detour_sets * costs.find + detour_tests * costs.region_test) +
                qp_iterations * costs.qp_iteration + subset_search + krows * costs.half_space +
                qp_start * costs.region_test + qp_iterations * costs.qp_iteration +
                costs.region_test + after_qp_cost + loose_refines * costs.refine +
                loose_scaled * costs.scaled_test + costs.region_test + costs.scaled_test +
                always_paid(costs) + stored_scan;
  w.instructions = max_instructions > 0 ? std::min(w.by_limits, max_instructions) : w.by_limits;
  return w;
}

}  // namespace flatmpc::codegen
