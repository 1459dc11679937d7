#include "flatmpc/index/explicit_solution.hpp"

#define BOOST_ALLOW_DEPRECATED_HEADERS
#include <boost/geometry.hpp>
#include <boost/geometry/index/rtree.hpp>

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "flatmpc/index/parallel.hpp"
#include "region_choice.hpp"

namespace flatmpc::index {
namespace {

namespace bg = boost::geometry;
namespace bgi = boost::geometry::index;
// Every dimension up to the limit; a problem's unused coordinates are 0 in
// every box and query.
using BoxPoint = bg::model::point<double, kMaxParameters, bg::cs::cartesian>;
using Box = bg::model::box<BoxPoint>;
using Entry = std::pair<Box, int>;
using Tree = bgi::rtree<Entry, bgi::rstar<16>>;

// Boxes grow by this so that parameters within the boundary tolerance of a
// region (SPEC section 2) still fall in its box.
constexpr double kBoxMargin = 2 * kBoundaryTolerance;

BoxPoint point_of(const ParamVector& v, double shift) {
  BoxPoint p;
  bg::assign_zero(p);
  double c[kMaxParameters] = {};
  for (Eigen::Index d = 0; d < v.size(); ++d) c[d] = v(d) + shift;
  // Boost.Geometry's compile-time coordinate setters, unrolled.
  [&]<std::size_t... D>(std::index_sequence<D...>) {
    (bg::set<D>(p, c[D]), ...);
  }
  (std::make_index_sequence<kMaxParameters>{});
  return p;
}

// Region id of a store rebuilt from its active set; an error, or empty.
std::string rebuild(const MpqpMaps& maps, int outputs, const StoredRegion& s, SolutionRegion* r) {
  const auto law = maps.law(s.active, std::span<const int>(s.facets));
  if (!law) return "a region's active set is linearly dependent";
  const auto m = static_cast<Eigen::Index>(s.facets.size());
  const int p = maps.num_parameters();
  r->active = s.active;
  r->facets = s.facets;
  r->H.resize(m, p);
  r->h.resize(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    const int id = s.facets[static_cast<std::size_t>(i)];
    if (id >= maps.num_candidate_rows() || law->constant[id]) {
      return "a region refers to a half-space it does not have";
    }
    r->H.row(i) = law->rows.row(id);
    r->h(i) = law->rhs(id);
  }
  r->F = law->Fz.topRows(outputs);
  r->g = law->fz.head(outputs);
  r->gamma = law->gamma;
  r->alpha = law->alpha;
  r->beta = law->beta;
  r->lower = s.lower;
  r->upper = s.upper;
  r->facet_neighbor.assign(static_cast<std::size_t>(m), -1);
  return {};
}

// Per facet the region across it by the builder's move rule (the active set
// with the facet's row toggled), when there is one, and the symmetric lists
// of those neighbours: where the coverage certificate looks first.
void link_neighbors(int m, std::vector<SolutionRegion>* regions) {
  std::unordered_map<std::vector<int>, int, ActiveSetHash> id_of;
  for (std::size_t k = 0; k < regions->size(); ++k) {
    id_of.emplace((*regions)[k].active, static_cast<int>(k));
  }
  for (std::size_t k = 0; k < regions->size(); ++k) {
    SolutionRegion& r = (*regions)[k];
    for (std::size_t i = 0; i < r.facets.size(); ++i) {
      const int j = r.facets[i];
      if (j >= m) continue;
      std::vector<int> moved = r.active;
      const auto at = std::lower_bound(moved.begin(), moved.end(), j);
      if (at != moved.end() && *at == j) {
        moved.erase(at);
      } else {
        moved.insert(at, j);
      }
      const auto it = id_of.find(moved);
      if (it == id_of.end()) continue;
      r.facet_neighbor[i] = it->second;
      r.neighbors.push_back(it->second);
      (*regions)[static_cast<std::size_t>(it->second)].neighbors.push_back(static_cast<int>(k));
    }
  }
  for (SolutionRegion& r : *regions) {
    std::sort(r.neighbors.begin(), r.neighbors.end());
    r.neighbors.erase(std::unique(r.neighbors.begin(), r.neighbors.end()), r.neighbors.end());
  }
}

}  // namespace

struct ExplicitSolution::Index {
  Tree tree;
};

double SolutionRegion::violation(const ParamVector& th) const {
  if (H.rows() == 0) return -INFINITY;
  return (H * th - h).maxCoeff();
}

double SolutionRegion::violation_upto(const ParamVector& th, double tol) const {
  double worst = -INFINITY;
  for (Eigen::Index i = 0; i < H.rows(); ++i) {
    const double v = H.row(i).dot(th) - h(i);
    if (v > tol) return v;
    worst = std::max(worst, v);
  }
  return worst;
}

ExplicitSolution::ExplicitSolution(GeneralProblem p, MpqpMaps maps)
    : problem_(std::move(p)), maps_(std::move(maps)), index_(std::make_unique<Index>()) {}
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
  ExplicitSolution out(std::move(data.general), std::move(maps).value());
  out.info_ = info;
  out.outputs_ = out.problem_.num_outputs();
  const int p = out.num_parameters();
  out.regions_.resize(data.regions.size());
  std::vector<std::string> errors(data.regions.size());
  parallel_for(0, data.regions.size(), 64, [&](std::size_t k) {
    if (data.regions[k].lower.size() != p || data.regions[k].upper.size() != p) {
      errors[k] = "a region's box has the wrong dimension";
      return;
    }
    errors[k] = rebuild(out.maps_, out.outputs_, data.regions[k], &out.regions_[k]);
  });
  for (const std::string& e : errors) {
    if (!e.empty()) return make_error(ErrorCode::kCorrupt, e);
  }
  link_neighbors(out.mpqp().num_constraints(), &out.regions_);
  std::vector<Entry> entries;
  entries.reserve(out.regions_.size());
  for (std::size_t k = 0; k < out.regions_.size(); ++k) {
    const SolutionRegion& r = out.regions_[k];
    entries.emplace_back(Box(point_of(r.lower, -kBoxMargin), point_of(r.upper, kBoxMargin)),
                         static_cast<int>(k));
  }
  out.index_->tree = Tree(entries.begin(), entries.end());  // packed (bulk) load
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
    const SolutionRegion& r = regions_[static_cast<std::size_t>(at)];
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
  Choice choice;
  long long n = 0;
  const BoxPoint at = point_of(th, 0.0);
  for (auto it = index_->tree.qbegin(bgi::intersects(at)); it != index_->tree.qend(); ++it) {
    ++n;
    const double v =
        regions_[static_cast<std::size_t>(it->second)].violation_upto(th, kBoundaryTolerance);
    // Strictly inside: no other region holds th exactly (disjoint interiors).
    if (v < 0.0) {
      choice.exact = it->second;
      break;
    }
    choice.offer(it->second, v);
  }
  if (candidates) *candidates += n;
  return choice.best();
}

int ExplicitSolution::locate_linear(const ParamVector& th, long long* candidates) const {
  Choice choice;
  long long n = 0;
  for (int id = 0; id < num_regions(); ++id) {
    ++n;
    const double v = regions_[static_cast<std::size_t>(id)].violation_upto(th, kBoundaryTolerance);
    if (v < 0.0) {
      choice.exact = id;
      break;
    }
    choice.offer(id, v);
  }
  if (candidates) *candidates += n;
  return choice.best();
}

void ExplicitSolution::answer_in(int id, const ParamVector& th, SolutionAnswer* out) const {
  const SolutionRegion& r = region(id);
  out->region = id;
  out->z = r.F * th + r.g;
  out->cost = th.dot(r.gamma * th) + r.alpha.dot(th) + r.beta;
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
  std::size_t bytes = regions_.capacity() * sizeof(SolutionRegion);
  for (const SolutionRegion& r : regions_) {
    bytes +=
        (r.active.capacity() + r.facets.capacity() + r.facet_neighbor.capacity()) * sizeof(int);
    bytes +=
        sizeof(double) * static_cast<std::size_t>(r.H.size() + r.h.size() + r.F.size() +
                                                  r.g.size() + r.gamma.size() + r.alpha.size());
  }
  // The R-tree: one box and id per region, about 1.5 times over in its nodes.
  bytes += regions_.size() * (sizeof(Entry) * 3 / 2);
  return bytes;
}

}  // namespace flatmpc::index
