// The move rule: which active sets can lie across a facet of a critical
// region. Across the facet of row j the optimal active set changes by j
// (Tondel, Johansen and Bemporad 2003), or, at a facet of a row dependent
// on the active ones, by j swapped for one of them. Header-only: the
// index's neighbour search and the C exporter (codegen) share it.
#pragma once

#include <algorithm>
#include <span>
#include <vector>

namespace flatmpc::index {

// The move rule: the active sets that can lie across facet row j of a
// region with the sorted active rows `active`, in the order they are tried.
// First j toggled (dropped when active, else added); then, when j was
// added, j swapped for each active row in ascending order (the region
// across a facet of a dependent row). fn(drop) is called for each: -1 for
// the toggle, else the active row dropped; a true return stops. The one
// statement of the rule: the library's neighbour search and the C export's
// exception table follow it, and the exported C (fmpc_across in
// codegen/runtime/regions.inc) renders it in C, checked by tests/c_export_test.cpp.
template <class Fn>
void for_each_moved_set(std::span<const int> active, int j, Fn&& fn) {
  if (fn(-1)) return;
  if (std::binary_search(active.begin(), active.end(), j)) return;
  for (int drop : active) {
    if (fn(drop)) return;
  }
}

// The rows of the set for_each_moved_set names for drop (active with j
// toggled and drop dropped), in ascending order, each given to fn; false
// as soon as fn returns false.
template <class Fn>
bool visit_moved_set(std::span<const int> active, int j, int drop, Fn&& fn) {
  bool placed = false;  // j added or dropped
  for (int b : active) {
    if (b == drop) continue;
    if (b == j) {
      placed = true;
      continue;
    }
    if (!placed && j < b) {
      placed = true;
      if (!fn(j)) return false;
    }
    if (!fn(b)) return false;
  }
  return placed || fn(j);
}

// The set for_each_moved_set names for drop, built (sorted).
inline std::vector<int> moved_set(std::span<const int> active, int j, int drop) {
  std::vector<int> rows;
  rows.reserve(active.size() + 1);
  visit_moved_set(active, j, drop, [&](int v) {
    rows.push_back(v);
    return true;
  });
  return rows;
}

}  // namespace flatmpc::index
