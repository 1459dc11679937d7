// Internal to the index library: the R-tree over the regions' boxes that
// both kinds of explicit solution keep (the quadcopter's "rtree" locator and
// ExplicitSolution's cold search), and its one query. The regions whose
// boxes hold x are tested in the tree's order; the first that holds x
// strictly answers (interiors are disjoint, so it is the sequential search's
// answer too), else the least violated within the boundary tolerance
// (Choice, region_choice.hpp). Boxes grow by twice the tolerance, so every
// region holding x within it is among those tested.
//
// D: the coordinates compiled in; a table with fewer parameters leaves the
// others 0 in every box and query. P, K: the region views tested (fixed for
// the quadcopter, Dynamic for the other kinds). The tree keeps no reference
// to its table (an ExplicitSolution moves with its table): each query is
// given the table it was built from.
//
// Thread-safety: immutable after construction; locate() is const.
#pragma once

#define BOOST_ALLOW_DEPRECATED_HEADERS
#include <boost/geometry.hpp>
#include <boost/geometry/index/rtree.hpp>

#include <cstddef>
#include <utility>
#include <vector>

#include "flatmpc/index/region_table.hpp"
#include "region_choice.hpp"

namespace flatmpc::index::internal {

template <int D, int P, int K>
class BoxTree {
 public:
  BoxTree() = default;
  explicit BoxTree(const RegionTable& table) {
    std::vector<Entry> entries;
    entries.reserve(static_cast<std::size_t>(table.num_regions()));
    for (int id = 0; id < table.num_regions(); ++id) {
      const RegionView<P, K> r = table.view<P, K>(id);
      entries.emplace_back(Box(point_of(r.lower, -kBoxMargin), point_of(r.upper, kBoxMargin)), id);
    }
    tree_ = Tree(entries.begin(), entries.end());  // packed (bulk) load
  }

  // The answer at x (-1: none); candidates (optional) counts regions tested.
  template <class V>
  int locate(const RegionTable& table, const V& x, long long* candidates) const {
    Choice choice;
    long long n = 0;
    const Point at = point_of(x, 0.0);
    for (auto it = tree_.qbegin(boost::geometry::index::intersects(at)); it != tree_.qend(); ++it) {
      ++n;
      const double v = table.view<P, K>(it->second).violation_upto(x, kBoundaryTolerance);
      if (v < 0.0) {
        choice.exact = it->second;
        break;
      }
      choice.offer(it->second, v);
    }
    if (candidates) *candidates += n;
    return choice.best();
  }

  std::size_t memory_bytes() const {
    // Entries plus the R*-tree's nodes (about one per 10 entries at fill 16).
    return tree_.size() * sizeof(Entry) * 11 / 10 + sizeof(Tree);
  }

 private:
  using Point = boost::geometry::model::point<double, D, boost::geometry::cs::cartesian>;
  using Box = boost::geometry::model::box<Point>;
  using Entry = std::pair<Box, int>;
  using Tree = boost::geometry::index::rtree<Entry, boost::geometry::index::rstar<16>>;
  // Boxes grow by this so that states within the boundary tolerance of a
  // region (SPEC section 2) still fall in its box.
  static constexpr double kBoxMargin = 2 * kBoundaryTolerance;

  template <class V>
  static Point point_of(const V& v, double shift) {
    double c[D] = {};
    for (Eigen::Index d = 0; d < v.size() && d < D; ++d) c[d] = v(d) + shift;
    Point p;
    // Boost.Geometry's compile-time coordinate setters, unrolled.
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (boost::geometry::set<I>(p, c[I]), ...);
    }
    (std::make_index_sequence<D>{});
    return p;
  }

  Tree tree_;
};

}  // namespace flatmpc::index::internal
