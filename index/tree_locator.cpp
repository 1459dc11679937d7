#include "flatmpc/index/tree_locator.hpp"

#include <algorithm>
#include <chrono>
#include <numeric>

#include "nearest_point.hpp"
#include "region_choice.hpp"

namespace flatmpc::index {
namespace {

// Boxes are widened by this (as the R-tree's), and a region's half-spaces
// relaxed by slightly more than the boundary tolerance when deciding whether
// it meets a cell: a region that holds a state of the cell within the
// tolerance is always listed (listing a few extra only costs time).
constexpr double kBoxMargin = 2 * kBoundaryTolerance;
constexpr double kRelax = 1.5 * kBoundaryTolerance;
constexpr double kCellMargin = 1e-9;
// The root cell is X grown by this; outside it no region can hold a state
// by the boundary tolerance unless it is a sliver at the edge of X, and the
// sequential search answers those states.
constexpr double kRootMargin = 1e-6;

}  // namespace

class TreeLocator::Builder {
 public:
  // A region listed in a cell, with a point of it (relaxed) in the cell.
  struct Entry {
    int id;
    StateVector witness;
  };

  Builder(const ExplicitMpc& mpc, const TreeOptions& options, TreeLocator* out)
      : mpc_(mpc), options_(options), out_(out) {
    root_volume_ = (out->hi_ - out->lo_).prod();
  }

  // The root cell's entries: every region, with a witness point.
  std::vector<Entry> root_entries() {
    std::vector<Entry> all;
    const StateVector centre = 0.5 * (out_->lo_ + out_->hi_);
    for (int id = 0; id < static_cast<int>(mpc_.regions().size()); ++id) {
      Entry e{id, centre};
      // Every region lies in X; keep it even if the test is unsure.
      if (!meets(mpc_.regions()[id], out_->lo_, out_->hi_, centre, &e.witness)) {
        e.witness = 0.5 * (mpc_.regions()[id].lower + mpc_.regions()[id].upper);
      }
      all.push_back(e);
    }
    return all;
  }

  void build(std::uint32_t node, const StateVector& lo, const StateVector& hi,
             std::vector<Entry> cand, int depth, int stalls) {
    TreeShape& shape = out_->shape_;
    shape.depth = std::max(shape.depth, depth);
    const double n = static_cast<double>(cand.size());
    const double probability = (hi - lo).prod() / root_volume_;
    int dim = -1;
    double cut = 0.0;
    const bool worth = static_cast<int>(cand.size()) > options_.leaf_size &&
                       probability * (n - 1) >= options_.min_gain && depth < options_.max_depth &&
                       static_cast<long long>(out_->nodes_.size()) + 2 <= options_.max_nodes;
    if (worth) choose_cut(lo, hi, cand, &dim, &cut);
    if (dim < 0) {
      make_leaf(node, lo, hi, cand);
      return;
    }
    StateVector left_hi = hi, right_lo = lo;
    left_hi(dim) = cut;
    right_lo(dim) = cut;
    std::vector<Entry> left, right;
    for (const Entry& e : cand) {
      const Region& r = mpc_.regions()[e.id];
      const bool box_left = r.lower(dim) - kBoxMargin <= cut;
      const bool box_right = r.upper(dim) + kBoxMargin >= cut;
      if (!(box_left && box_right)) {
        (box_left ? left : right).push_back(e);
        continue;
      }
      // The witness certifies its own side; the other side needs a test,
      // started from the witness moved across the cut.
      const bool witness_left = e.witness(dim) <= cut;
      StateVector start = e.witness;
      start(dim) = cut;
      Entry other{e.id, start};
      const bool both = witness_left ? meets(r, right_lo, hi, start, &other.witness)
                                     : meets(r, lo, left_hi, start, &other.witness);
      (witness_left ? left : right).push_back(e);
      if (both) (witness_left ? right : left).push_back(other);
    }
    const double share = (cut - lo(dim)) / (hi(dim) - lo(dim));
    const double expected = share * static_cast<double>(left.size()) +
                            (1 - share) * static_cast<double>(right.size()) + options_.cut_cost;
    const bool pays = expected < n;
    if (!pays && stalls >= options_.max_stalls) {
      make_leaf(node, lo, hi, cand);
      return;
    }
    cand = {};
    const auto child = static_cast<std::uint32_t>(out_->nodes_.size());
    out_->nodes_.emplace_back();
    out_->nodes_.emplace_back();
    Node& node_ref = out_->nodes_[node];
    node_ref.dim = dim;
    node_ref.cut = cut;
    node_ref.index = child;
    const int next_stalls = pays ? 0 : stalls + 1;
    build(child, lo, left_hi, std::move(left), depth + 1, next_stalls);
    build(child + 1, right_lo, hi, std::move(right), depth + 1, next_stalls);
  }

 private:
  // The cut minimising the expected number of regions listed on the side a
  // uniformly drawn state falls in, counted with the regions' boxes; when
  // the boxes cannot tell (they all span the cell), the middle of the widest
  // side relative to X, where the exact tests may still separate regions.
  void choose_cut(const StateVector& lo, const StateVector& hi, const std::vector<Entry>& cand,
                  int* dim, double* cut) const {
    const auto& regions = mpc_.regions();
    const double n = static_cast<double>(cand.size());
    double best = n;
    std::vector<double> starts, ends;
    for (int d = 0; d < kStateDim; ++d) {
      const double w = hi(d) - lo(d);
      if (!(w > 1e-9 * (out_->hi_(d) - out_->lo_(d)))) continue;
      starts.clear();
      ends.clear();
      for (const Entry& e : cand) {
        starts.push_back(std::max(regions[e.id].lower(d) - kBoxMargin, lo(d)));
        ends.push_back(std::min(regions[e.id].upper(d) + kBoxMargin, hi(d)));
      }
      std::sort(starts.begin(), starts.end());
      std::sort(ends.begin(), ends.end());
      // Sweep the cut over the box edges: left = boxes starting at or
      // before it, right = boxes ending at or after it.
      std::vector<double> events;
      events.reserve(2 * cand.size());
      for (double s : starts)
        if (s > lo(d) && s < hi(d)) events.push_back(s);
      for (double e : ends)
        if (e > lo(d) && e < hi(d)) events.push_back(e);
      std::sort(events.begin(), events.end());
      events.erase(std::unique(events.begin(), events.end()), events.end());
      for (double s : events) {
        const double nl =
            static_cast<double>(std::upper_bound(starts.begin(), starts.end(), s) - starts.begin());
        const double nr =
            static_cast<double>(ends.end() - std::lower_bound(ends.begin(), ends.end(), s));
        const double cost = ((s - lo(d)) * nl + (hi(d) - s) * nr) / w;
        if (cost < best - 1e-9) {
          best = cost;
          *dim = d;
          *cut = s;
        }
      }
    }
    if (*dim >= 0) return;
    double widest = 0.0;
    for (int d = 0; d < kStateDim; ++d) {
      const double rel = (hi(d) - lo(d)) / (out_->hi_(d) - out_->lo_(d));
      if (rel > widest) {
        widest = rel;
        *dim = d;
      }
    }
    if (widest < 1e-9) {
      *dim = -1;
      return;
    }
    *cut = 0.5 * (lo(*dim) + hi(*dim));
  }

  // Whether {H x <= h + relax} meets the cell (grown by kCellMargin): the
  // point of it nearest to start exists (then written to witness). Unsure
  // answers (iteration limit) count as meeting, with start as witness.
  bool meets(const Region& r, const StateVector& lo, const StateVector& hi,
             const StateVector& start, StateVector* witness) {
    *witness = start;
    if (r.violation(start) <= kRelax && (start.array() >= lo.array()).all() &&
        (start.array() <= hi.array()).all()) {
      return true;  // start itself is a witness
    }
    ++out_->shape_.membership_tests;
    const Eigen::Index rows = r.H.rows();
    G_.resize(rows + 2 * kStateDim, kStateDim);
    b_.resize(rows + 2 * kStateDim);
    G_.topRows(rows) = r.H;
    b_.head(rows) = r.h.array() + kRelax;
    G_.block(rows, 0, kStateDim, kStateDim).setIdentity();
    b_.segment(rows, kStateDim) = hi.array() + kCellMargin;
    G_.bottomRows(kStateDim) = -Eigen::MatrixXd::Identity(kStateDim, kStateDim);
    b_.tail(kStateDim) = -(lo.array() - kCellMargin);
    const NearestPoint near = nearest_point(G_, b_, start);
    if (near.outcome == QpOutcome::kOptimal) *witness = near.point;
    return near.outcome != QpOutcome::kInfeasible;
  }

  void make_leaf(std::uint32_t node, const StateVector& lo, const StateVector& hi,
                 const std::vector<Entry>& entries) {
    std::vector<int> cand;
    for (const Entry& e : entries) cand.push_back(e.id);
    // Regions whose boxes cover more of the cell first: a strict hit ends
    // the query early.
    const auto& regions = mpc_.regions();
    std::vector<double> share(cand.size(), 1.0);
    for (size_t i = 0; i < cand.size(); ++i) {
      const Region& r = regions[cand[i]];
      for (int d = 0; d < kStateDim; ++d) {
        const double w = hi(d) - lo(d);
        if (w <= 0) continue;
        const double in = std::min(r.upper(d), hi(d)) - std::max(r.lower(d), lo(d));
        share[i] *= std::clamp(in / w, 0.0, 1.0);
      }
    }
    std::vector<size_t> order(cand.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      return share[a] > share[b] || (share[a] == share[b] && cand[a] < cand[b]);
    });
    Node& n = out_->nodes_[node];
    n.dim = -1;
    n.index = static_cast<std::uint32_t>(out_->entries_.size());
    n.count = static_cast<std::uint32_t>(cand.size());
    long long rows = 0;
    for (size_t i : order) {
      out_->entries_.push_back(cand[i]);
      rows += regions[cand[i]].H.rows();
    }
    TreeShape& shape = out_->shape_;
    ++shape.leaves;
    shape.entries += static_cast<long long>(cand.size());
    shape.max_leaf = std::max(shape.max_leaf, static_cast<int>(cand.size()));
    shape.max_leaf_rows = std::max(shape.max_leaf_rows, rows);
  }

  const ExplicitMpc& mpc_;
  const TreeOptions& options_;
  TreeLocator* out_;
  double root_volume_ = 1.0;
  Eigen::MatrixXd G_;  // membership test workspace
  Eigen::VectorXd b_;
};

TreeLocator::TreeLocator(const ExplicitMpc& mpc, const TreeOptions& options) : mpc_(mpc) {
  const auto start = std::chrono::steady_clock::now();
  Eigen::VectorXd lo, hi;
  mpc.problem().mpc.X.axis_bounds(&lo, &hi);
  lo_ = lo.array() - kRootMargin;
  hi_ = hi.array() + kRootMargin;
  nodes_.emplace_back();
  Builder builder(mpc, options, this);
  builder.build(0, lo_, hi_, builder.root_entries(), 0, 0);
  nodes_.shrink_to_fit();
  entries_.shrink_to_fit();
  shape_.nodes = static_cast<long long>(nodes_.size());
  shape_.build_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

int TreeLocator::locate(const StateVector& x, int, LocateStats* stats) const {
  if ((x.array() < lo_.array()).any() || (x.array() > hi_.array()).any()) {
    long long n = 0;
    const int id = mpc_.locate_first_hit(x, &n);
    if (stats) stats->candidates += n;
    return id;
  }
  const Node* node = nodes_.data();
  while (node->dim >= 0) node = &nodes_[node->index + (x(node->dim) > node->cut ? 1 : 0)];
  Choice choice;
  const auto& regions = mpc_.regions();
  std::uint32_t tested = 0;
  for (; tested < node->count; ++tested) {
    const int id = entries_[node->index + tested];
    const double v = regions[id].violation_upto(x, kBoundaryTolerance);
    if (v < 0.0) {  // strictly inside: interiors are disjoint
      choice.exact = id;
      ++tested;
      break;
    }
    choice.offer(id, v);
  }
  if (stats) stats->candidates += tested;
  return choice.best();
}

std::size_t TreeLocator::memory_bytes() const {
  return nodes_.size() * sizeof(Node) + entries_.size() * sizeof(std::int32_t);
}

}  // namespace flatmpc::index
