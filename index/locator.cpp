#include "flatmpc/index/locator.hpp"

#include <algorithm>
#include <cmath>

#include "box_tree.hpp"
#include "facet_walk.hpp"
#include "flatmpc/index/tree_locator.hpp"
#include "grid_locator.hpp"
#include "region_choice.hpp"

namespace flatmpc::index {
namespace {

// The sequential search with an early exit: regions in id order, each left
// at its first row violated by more than the tolerance, stopping at the
// first region that holds x exactly (ExplicitMpc::locate_first_hit). Its
// time depends on the regions' order: region 0, the unconstrained law, holds
// most random states and is tested first.
class FirstHitLocator final : public Locator {
 public:
  explicit FirstHitLocator(const ExplicitMpc& mpc) : mpc_(mpc) {}
  std::string name() const override { return "first_hit"; }
  int locate(const StateVector& x, int, LocateStats* stats) const override {
    long long n = 0;
    const int id = mpc_.locate_first_hit(x, &n);
    if (stats) stats->candidates += n;
    return id;
  }
  std::size_t memory_bytes() const override { return 0; }

 private:
  const ExplicitMpc& mpc_;
};

// The paper's sequential search as MPT3 evaluates and exports it: every
// region is tested, and among those holding x the one with the least cost
// wins (MPT3's tie-break; on a shared facet the laws agree). It never stops
// early, so its time does not depend on the regions' order. As in
// locate_first_hit, a region holding x only within the boundary tolerance
// counts when none holds it exactly (the least violated).
class LinearLocator final : public Locator {
 public:
  explicit LinearLocator(const ExplicitMpc& mpc) : mpc_(mpc) {}
  std::string name() const override { return "linear"; }
  int locate(const StateVector& x, int, LocateStats* stats) const override {
    const auto& regions = mpc_.regions();
    int best = -1;
    double best_cost = INFINITY;
    LooseChoice near;
    for (int id = 0; id < static_cast<int>(regions.size()); ++id) {
      const double v = regions[id].violation_upto(x, kBoundaryTolerance);
      if (v > 0.0) {
        near.offer(id, v);
        continue;
      }
      const double cost = regions[id].cost(x);
      if (cost < best_cost) {
        best_cost = cost;
        best = id;
      }
    }
    if (stats) stats->candidates += static_cast<long long>(regions.size());
    return best >= 0 ? best : near.id;
  }
  std::size_t memory_bytes() const override { return 0; }

 private:
  const ExplicitMpc& mpc_;
};

class RTreeLocator final : public Locator {
 public:
  explicit RTreeLocator(const ExplicitMpc& mpc) : mpc_(mpc), tree_(mpc.table()) {}
  std::string name() const override { return "rtree"; }
  int locate(const StateVector& x, int, LocateStats* stats) const override {
    return tree_.locate(mpc_.table(), x, stats ? &stats->candidates : nullptr);
  }
  std::size_t memory_bytes() const override { return tree_.memory_bytes(); }

 private:
  const ExplicitMpc& mpc_;
  internal::BoxTree<kStateDim, kStateDim, kInputDim> tree_;
};

class WalkLocator final : public Locator {
 public:
  explicit WalkLocator(const ExplicitMpc& mpc) : cold_(mpc), walk_(mpc, cold_) {}
  std::string name() const override { return "walk"; }
  int locate(const StateVector& x, int hint, LocateStats* stats) const override {
    const int id = walk_.walk(walk_.query(x), hint, stats);
    if (id >= 0) return id;
    if (stats) stats->fell_back = true;
    return cold_.locate(x, -1, stats);
  }
  std::size_t memory_bytes() const override { return cold_.memory_bytes() + walk_.memory_bytes(); }

 private:
  RTreeLocator cold_;
  internal::FacetWalk walk_;
};

}  // namespace

EvalStatus evaluate(const ExplicitMpc& mpc, const Locator& locator, const StateVector& x,
                    double psi, LookupMode mode, Control* out, int hint, Detail detail) {
  if (!x.allFinite() || !std::isfinite(psi)) return EvalStatus::kInvalidInput;
  const int id = locator.locate(x, hint);
  if (id >= 0) {
    mpc.control_in(id, x, psi, out);
    if (detail == Detail::kPlan) mpc.plan_in(id, x, &out->sequence);
    return EvalStatus::kOk;
  }
  if (mode == LookupMode::kStrict) return EvalStatus::kOutsideFeasibleSet;
  const StateVector xc = mpc.clip_into_domain(x);
  const int clipped_region = xc != x ? locator.locate(xc, hint) : -1;
  return mpc.evaluate_outside(x, psi, mode, out, clipped_region, detail);
}

std::vector<std::string> locator_names() {
  return {"linear", "first_hit", "rtree", "walk", "grid", "tree"};
}

bool is_locator_name(const std::string& name) {
  const auto names = locator_names();
  return name == "sequential" || std::find(names.begin(), names.end(), name) != names.end();
}

std::unique_ptr<Locator> make_locator(const std::string& name, const ExplicitMpc& mpc) {
  if (name == "linear" || name == "sequential") return std::make_unique<LinearLocator>(mpc);
  if (name == "first_hit") return std::make_unique<FirstHitLocator>(mpc);
  if (name == "rtree") return std::make_unique<RTreeLocator>(mpc);
  if (name == "walk") return std::make_unique<WalkLocator>(mpc);
  if (name == "grid") return internal::make_grid_locator(mpc);
  if (name == "tree") return std::make_unique<TreeLocator>(mpc);
  return nullptr;
}

}  // namespace flatmpc::index
