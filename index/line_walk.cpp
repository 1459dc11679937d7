#include "line_walk.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "flatmpc/index/region_points.hpp"

namespace flatmpc::index::internal {
namespace {

// A row (unit normal and offset) rounded to 1e-6: rows of two regions that
// share a facet are one hyperplane computed twice, equal far within that.
// Two hyperplanes that round alike only add candidates; a shared one that
// rounds apart (a coefficient on a rounding boundary) only loses one, and
// the walk gives up where no other candidate holds the point.
using Key = std::array<std::int64_t, kStateDim + 1>;

template <class Row>
Key key_of(const Row& a, double b, double sign) {
  Key k;
  for (int i = 0; i < kStateDim; ++i) k[i] = std::llround(sign * a(i) * 1e6);
  k[kStateDim] = std::llround(sign * b * 1e6);
  return k;
}

// The exit point is this far (in the state's units) past the crossing: far
// above the rounding of a row's value, far below any region's width the
// walk must not skip (a region thinner than this along the segment is
// crossed without being entered).
constexpr double kPush = 1e-9;

}  // namespace

LineWalk::LineWalk(const ExplicitMpc& mpc) : mpc_(mpc) {
  const int n = mpc.num_regions();
  row_first_.assign(n + 1, 0);
  for (int r = 0; r < n; ++r) {
    row_first_[r + 1] = row_first_[r] + static_cast<std::int32_t>(mpc.region(r).H.rows());
  }
  const int rows = row_first_[n];
  std::vector<std::pair<Key, std::int32_t>> keyed;  // (key, row)
  keyed.reserve(rows);
  for (int r = 0; r < n; ++r) {
    const Region reg = mpc.region(r);
    for (int i = 0; i < reg.H.rows(); ++i) {
      keyed.emplace_back(key_of(reg.H.row(i), reg.h(i), 1.0), row_first_[r] + i);
    }
  }
  std::sort(keyed.begin(), keyed.end());
  // Groups in key order; a region appears once in a group.
  std::vector<Key> group_key;
  std::vector<int> region_of_row(rows);
  for (int r = 0; r < n; ++r) {
    std::fill(region_of_row.begin() + row_first_[r], region_of_row.begin() + row_first_[r + 1], r);
  }
  for (std::size_t k = 0; k < keyed.size();) {
    group_key.push_back(keyed[k].first);
    group_first_.push_back(static_cast<std::int32_t>(members_.size()));
    const std::size_t begin = members_.size();
    for (; k < keyed.size() && keyed[k].first == group_key.back(); ++k) {
      members_.push_back(region_of_row[keyed[k].second]);
    }
    std::sort(members_.begin() + begin, members_.end());
    members_.erase(std::unique(members_.begin() + begin, members_.end()), members_.end());
  }
  group_first_.push_back(static_cast<std::int32_t>(members_.size()));
  boxes_.resize(static_cast<std::size_t>(n));
  for (int r = 0; r < n; ++r) {
    const Region reg = mpc.region(r);
    for (int d = 0; d < kStateDim; ++d) {
      // Rounded outwards, so the float box still holds the region.
      boxes_[r].lo[d] = std::nextafter(static_cast<float>(reg.lower(d)), -INFINITY);
      boxes_[r].hi[d] = std::nextafter(static_cast<float>(reg.upper(d)), INFINITY);
    }
  }
  const std::vector<InteriorPoint> balls = region_centres(mpc);
  centres_.resize(static_cast<std::size_t>(n));
  for (int r = 0; r < n; ++r) {
    centres_[r] = balls[r].radius > 0.0 ? balls[r].x : StateVector::Constant(NAN);
  }
  reversed_group_.assign(rows, -1);
  for (int r = 0; r < n; ++r) {
    const Region reg = mpc.region(r);
    for (int i = 0; i < reg.H.rows(); ++i) {
      const Key want = key_of(reg.H.row(i), reg.h(i), -1.0);
      const auto it = std::lower_bound(group_key.begin(), group_key.end(), want);
      if (it != group_key.end() && *it == want) {
        reversed_group_[row_first_[r] + i] = static_cast<std::int32_t>(it - group_key.begin());
      }
    }
  }
}

LineWalk::Pass LineWalk::pass(int r, const StateVector& from, const StateVector& x,
                              double s) const {
  const Region reg = mpc_.region(r);
  Pass out;
  for (int i = 0; i < reg.H.rows(); ++i) {
    const double at_from = reg.H.row(i).dot(from) - reg.h(i);
    const double at_x = reg.H.row(i).dot(x) - reg.h(i);  // as Region::violation
    out.at_x = std::max(out.at_x, at_x);
    out.at_s = std::max(out.at_s, at_from + s * (at_x - at_from));
    if (at_x > at_from) {
      const double leave = -at_from / (at_x - at_from);
      if (leave < out.exit) {
        out.exit = leave;
        out.row = i;
      }
    }
  }
  return out;
}

bool LineWalk::box_holds(int r, const StateVector& p) const {
  const Box& b = boxes_[r];
  for (int d = 0; d < kStateDim; ++d) {
    if (p(d) < b.lo[d] - kPush || p(d) > b.hi[d] + kPush) return false;
  }
  return true;
}

int LineWalk::cross(int r, int row, const StateVector& from, const StateVector& x, double t,
                    double s, Pass* next, LocateStats* stats) const {
  const Region reg = mpc_.region(r);
  const StateVector p = from + s * (x - from);
  // Holds p, and the segment goes on inside it beyond t (so the walk
  // moves forward).
  auto usable = [&](int c) {
    if (c < 0 || c == r) return false;
    if (stats) ++stats->candidates;
    *next = pass(c, from, x, s);
    return next->at_s <= kBoundaryTolerance && next->exit > t;
  };
  const int named = reg.facet_neighbor[row];
  if (usable(named)) return named;
  auto from_group = [&](int i) {
    const std::int32_t g = reversed_group_[row_first_[r] + i];
    if (g < 0) return -1;
    for (std::int32_t k = group_first_[g]; k < group_first_[g + 1]; ++k) {
      const int c = members_[k];
      if (c != named && box_holds(c, p) && usable(c)) return c;
    }
    return -1;
  };
  if (const int c = from_group(row); c >= 0) return c;
  // The segment leaves by a face where rows meet: the region beyond may
  // carry one of the others.
  const StateVector q = from + t * (x - from);
  for (int i = 0; i < reg.H.rows(); ++i) {
    if (i == row || std::abs(reg.H.row(i).dot(q) - reg.h(i)) > kPush) continue;
    if (const int c = from_group(i); c >= 0) return c;
  }
  return -1;
}

int LineWalk::walk(const StateVector& from, int start, const StateVector& x, LocateStats* stats,
                   bool* boundary) const {
  if (boundary) *boundary = false;
  if (start < 0 || start >= mpc_.num_regions()) return -1;
  if (stats) ++stats->candidates;
  Pass at = pass(start, from, x, 0.0);
  if (at.at_s > kBoundaryTolerance) return -1;  // start does not hold from
  const double push = kPush / std::max((x - from).norm(), kPush);
  double t = 0.0;
  for (int r = start, step = 0;; ++step) {
    // Only a region that holds x exactly is the answer: within the
    // tolerance only, the choice among regions is the cold locator's.
    if (at.at_x <= 0.0) return r;
    if (at.row < 0 || step == kMaxSteps) return -1;
    t = std::max(t, at.exit);
    const int row = at.row;
    const int next = cross(r, row, from, x, t, std::min(1.0, t + push), &at, stats);
    if (next < 0) {
      if (boundary) {
        *boundary =
            mpc_.region(r).facet_neighbor[row] < 0 && reversed_group_[row_first_[r] + row] < 0;
      }
      return -1;
    }
    r = next;
    if (stats) ++stats->walk_steps;
  }
}

int LineWalk::walk_from(int start, const StateVector& x, LocateStats* stats, bool* boundary) const {
  if (boundary) *boundary = false;
  if (!has_centre(start)) return -1;
  return walk(centres_[start], start, x, stats, boundary);
}

std::size_t LineWalk::memory_bytes() const {
  return (row_first_.size() + reversed_group_.size() + group_first_.size() + members_.size()) *
             sizeof(std::int32_t) +
         boxes_.size() * sizeof(Box) + centres_.size() * sizeof(StateVector);
}

}  // namespace flatmpc::index::internal
