#include "flatmpc/index/distinct_laws.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace flatmpc::index {
namespace {

// Groups the rows of coefficient vectors that agree to within tol: sorted
// lexicographically on values snapped to a grid of tol, then neighbours in
// that order are compared exactly against tol (snapping alone would split a
// pair that straddles a grid line). Returns the group of each item, groups
// numbered by first appearance.
std::vector<int> group(const std::vector<std::vector<double>>& items, double tol, int* groups) {
  const int n = static_cast<int>(items.size());
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::vector<std::vector<long long>> snapped(n);
  for (int i = 0; i < n; ++i) {
    snapped[i].reserve(items[i].size());
    for (double v : items[i]) snapped[i].push_back(std::llround(v / tol));
  }
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    if (snapped[a] != snapped[b]) return snapped[a] < snapped[b];
    return a < b;
  });
  auto equal = [&](int a, int b) {
    for (size_t k = 0; k < items[a].size(); ++k) {
      if (std::abs(items[a][k] - items[b][k]) > tol) return false;
    }
    return true;
  };
  std::vector<int> leader(n, -1);  // per item: the smallest id of its run
  for (int i = 0; i < n; ++i) {
    const int cur = order[i];
    leader[cur] = (i > 0 && equal(order[i - 1], cur)) ? leader[order[i - 1]] : cur;
  }
  // Runs are numbered by their smallest member's id.
  std::vector<int> smallest(n, n);
  for (int i = 0; i < n; ++i) smallest[leader[i]] = std::min(smallest[leader[i]], i);
  std::vector<int> id_of(n, -1), out(n);
  *groups = 0;
  for (int i = 0; i < n; ++i) {
    const int key = smallest[leader[i]];
    if (id_of[key] < 0) id_of[key] = (*groups)++;
    out[i] = id_of[key];
  }
  return out;
}

}  // namespace

DistinctLaws distinct_laws(const ExplicitMpc& mpc, double tol) {
  const RegionList regions = mpc.regions();
  std::vector<std::vector<double>> plans, moves;
  plans.reserve(regions.size());
  moves.reserve(regions.size());
  for (const Region& r : regions) {
    const std::optional<ActiveSetLaw> law = mpc.maps().plan_law(r.active);
    std::vector<double> p;
    if (law) {
      p.assign(law->Fz.data(), law->Fz.data() + law->Fz.size());
      p.insert(p.end(), law->fz.data(), law->fz.data() + law->fz.size());
    }
    plans.push_back(std::move(p));
    const Eigen::Matrix<double, kInputDim, kStateDim> F = r.F;
    std::vector<double> m(F.data(), F.data() + F.size());
    m.insert(m.end(), r.mu.data(), r.mu.data() + kInputDim);
    moves.push_back(std::move(m));
  }
  DistinctLaws out;
  group(plans, tol, &out.plans);
  out.first_move_of_region = group(moves, tol, &out.first_moves);
  return out;
}

}  // namespace flatmpc::index
