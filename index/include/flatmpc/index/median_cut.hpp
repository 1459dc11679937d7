// The cut of a k-d tree over points that may share coordinates: the index
// library's seed tree (index/seed_tree.hpp) and the C export's
// (codegen/c_tables.cpp) split their cells with it.
//
// A query goes right of a cut when its coordinate is at least the cut's, so
// points that share the cut's coordinate must all go one way, or the ones
// left behind are lost to the queries at their own point (near the corners
// of X, dozens of regions' centres share a coordinate: with ties split by
// index, 7 % of them led elsewhere).
#pragma once

#include <algorithm>
#include <vector>

namespace flatmpc::index {

// Among points order[begin, end), the axis along which coord(point, axis)
// spreads most (axes 0 .. axes - 1; the first on ties).
template <class Coord>
int widest_axis(const std::vector<int>& order, int begin, int end, int axes, Coord coord) {
  int axis = 0;
  bool first = true;
  decltype(coord(0, 0)) widest{};
  for (int d = 0; d < axes; ++d) {
    if (begin >= end) break;
    auto lo = coord(order[begin], d), hi = lo;
    for (int k = begin + 1; k < end; ++k) {
      lo = std::min(lo, coord(order[k], d));
      hi = std::max(hi, coord(order[k], d));
    }
    if (first || hi - lo > widest) widest = hi - lo, axis = d, first = false;
  }
  return axis;
}

// Sorts order[begin, end) by coord(point) (ties by point index, so that the
// tree does not depend on the library's sort) and returns where its right
// side starts: near rank `target` (begin <= target <= end), at the start or
// the end of the run of equal coordinates there, whichever is nearer (the
// end where the run starts the range: a left side is kept; end: everything
// left, where every point shares the coordinate).
template <class Coord>
int rank_cut(std::vector<int>& order, int begin, int end, int target, Coord coord) {
  std::sort(order.begin() + begin, order.begin() + end,
            [&](int p, int q) { return coord(p) < coord(q) || (coord(p) == coord(q) && p < q); });
  int mid = std::clamp(target, begin, end);
  if (mid < end) {
    const auto v = coord(order[mid]);
    int first = mid, last = mid;
    while (first > begin && coord(order[first - 1]) == v) --first;
    while (last < end && coord(order[last]) == v) ++last;
    mid = (mid - first <= last - mid || last == end) && first > begin ? first : last;
  }
  return mid;
}

// rank_cut at the median.
template <class Coord>
int median_cut(std::vector<int>& order, int begin, int end, Coord coord) {
  return rank_cut(order, begin, end, begin + (end - begin) / 2, coord);
}

}  // namespace flatmpc::index
