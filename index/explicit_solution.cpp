#include "flatmpc/index/explicit_solution.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "box_tree.hpp"
#include "flatmpc/index/parallel.hpp"
#include "region_choice.hpp"

namespace flatmpc::index {

// Every dimension up to the limit; a problem's unused coordinates are 0 in
// every box and query.
struct ExplicitSolution::Index {
  internal::BoxTree<kMaxParameters, Eigen::Dynamic, Eigen::Dynamic> tree;
};

ExplicitSolution::ExplicitSolution(GeneralProblem p, RegionTable table)
    : problem_(std::move(p)), table_(std::move(table)), index_(std::make_unique<Index>()) {}
ExplicitSolution::ExplicitSolution(ExplicitSolution&&) noexcept = default;
ExplicitSolution& ExplicitSolution::operator=(ExplicitSolution&&) noexcept = default;
ExplicitSolution::~ExplicitSolution() = default;

Result<ExplicitSolution> ExplicitSolution::load(const std::string& path) {
  StoreFileInfo info;
  auto data = read_store(path, &info);
  if (!data) return data.error();
  if (data.value().kind == ProblemKind::kQuadcopter) {
    return make_error(ErrorCode::kUnsupported,
                      path + ": a quadcopter store (SPEC section 1), not an mpqp or lti one");
  }
  auto out = from_data(std::move(data).value(), info);
  if (!out) return make_error(out.error().code, path + ": " + out.error().message);
  return out;
}

Result<ExplicitSolution> ExplicitSolution::from_data(StoreData data, const StoreFileInfo& info) {
  if (data.kind == ProblemKind::kQuadcopter) {
    return make_error(ErrorCode::kInvalidArgument, "the quadcopter's store is an ExplicitMpc");
  }
  auto q = condensed(data.general);
  if (!q) return q.error();
  auto maps = MpqpMaps::create(q.value());
  if (!maps) return maps.error();
  const int outputs = data.general.num_outputs();
  auto table = RegionTable::build(std::move(maps).value(), outputs, data.regions);
  if (!table) return table.error();
  ExplicitSolution out(std::move(data.general), std::move(table).value());
  out.info_ = info;
  out.index_->tree = internal::BoxTree<kMaxParameters, Eigen::Dynamic, Eigen::Dynamic>(out.table_);
  // Walks start at the region holding the parameter box's centre (or the
  // first region the R-tree names near it).
  Eigen::VectorXd lo, hi;
  out.mpqp().domain.axis_bounds(&lo, &hi);
  const ParamVector centre = 0.5 * (lo + hi);
  const int at_centre = out.locate_rtree(centre);
  out.seed_ = at_centre >= 0 ? at_centre : 0;
  return out;
}

int ExplicitSolution::locate(const ParamVector& th, long long* candidates) const {
  int at = seed_, came_from = -1;
  long long n = 0;
  int seen[kMaxWalk];
  for (int step = 0; step < kMaxWalk && at >= 0; ++step) {
    seen[step] = at;
    ++n;
    const SolutionRegion r = region(at);
    double worst = -INFINITY;
    Eigen::Index row = -1;
    for (Eigen::Index i = 0; i < r.H.rows(); ++i) {
      const double v = r.H.row(i).dot(th) - r.h(i);
      if (v > worst) {
        worst = v;
        row = i;
      }
    }
    if (worst <= 0.0) {
      if (candidates) *candidates += n;
      return at;
    }
    const int next = row >= 0 ? r.facet_neighbor[static_cast<std::size_t>(row)] : -1;
    if (next < 0 || next == came_from || std::find(seen, seen + step + 1, next) != seen + step + 1)
      break;
    came_from = at;
    at = next;
  }
  if (candidates) *candidates += n;
  return locate_rtree(th, candidates);
}

int ExplicitSolution::locate_rtree(const ParamVector& th, long long* candidates) const {
  return index_->tree.locate(table_, th, candidates);
}

int ExplicitSolution::locate_linear(const ParamVector& th, long long* candidates) const {
  return table_.locate_first_hit<Eigen::Dynamic, Eigen::Dynamic>(th, candidates);
}

void ExplicitSolution::answer_in(int id, const ParamVector& th, SolutionAnswer* out) const {
  const SolutionRegion r = region(id);
  out->region = id;
  out->z = r.F * th + r.mu;
  out->cost = r.cost(th);
}

EvalStatus ExplicitSolution::solve(const ParamVector& th, SolutionAnswer* out) const {
  if (th.size() != num_parameters() || !th.allFinite()) return EvalStatus::kInvalidInput;
  if (mpqp().domain.max_violation(th) > kBoundaryTolerance) return EvalStatus::kOutsideFeasibleSet;
  const int id = locate(th);
  if (id < 0) return EvalStatus::kOutsideFeasibleSet;
  answer_in(id, th, out);
  return EvalStatus::kOk;
}

std::size_t ExplicitSolution::memory_bytes() const {
  return table_.memory_bytes() + index_->tree.memory_bytes();
}

}  // namespace flatmpc::index
