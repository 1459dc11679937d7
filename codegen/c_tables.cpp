#include "c_tables.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <map>
#include <span>

#include "flatmpc/index/feasible_set_rows.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/median_cut.hpp"
#include "flatmpc/index/move_rule.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/region_points.hpp"

namespace flatmpc::codegen::internal {
namespace {

// The regions the C walk's move rule (fmpc_across) names across facet row j
// of a region with these active rows: *first by dropping j when active, else
// adding it; *swapped by that, else swapping j for each active row in
// ascending order (the C's swap search). -1 when none is a region.
void c_move_rule(const std::map<std::vector<int>, int>& by_active, std::span<const int> active,
                 int j, int nz, int* first, int* swapped) {
  *first = *swapped = -1;
  index::for_each_moved_set(active, j, [&](int drop) {
    const std::vector<int> rows = index::moved_set(active, j, drop);
    int found = -1;
    if (static_cast<int>(rows.size()) <= nz) {
      const auto f = by_active.find(rows);
      if (f != by_active.end()) found = f->second;
    }
    if (drop < 0) *first = found;
    *swapped = found;
    return found >= 0;  // the C stops at the first region found
  });
}

// Where the move rule names no region across facet i of r, the facet is
// shared with several regions (or bounds the feasible set): the region just
// beyond it at most of 13 points of the facet (nearest to r's box centre and
// to that centre moved by half the box along each axis, both ways), the
// lowest id on ties; -1 when none.
int region_across_most(const index::Region& r, int i, const index::Locator& point_query) {
  const index::StateVector mid = 0.5 * (r.lower + r.upper), half = 0.5 * (r.upper - r.lower);
  std::map<int, int> hits;
  for (int t = -1; t < 2 * index::kStateDim; ++t) {
    index::StateVector toward = mid;
    if (t >= 0) toward(t / 2) += (t % 2 ? -0.5 : 0.5) * half(t / 2);
    const int beyond = index::region_beyond_facet(r, i, point_query, toward);
    if (beyond >= 0) ++hits[beyond];
  }
  int best = -1, most = 0;
  for (const auto& [id, n] : hits) {
    if (n > most) {
      best = id;
      most = n;
    }
  }
  return best;
}

void walk_exceptions(const index::ExplicitMpc& mpc, const index::Locator& point_query,
                     WalkExceptions* essential, WalkExceptions* all) {
  const int m = mpc.mpqp().num_constraints(), nz = mpc.mpqp().num_decisions();
  std::map<std::vector<int>, int> by_active;
  const auto& regions = mpc.regions();
  for (size_t id = 0; id < regions.size(); ++id)
    by_active.emplace(std::vector<int>(regions[id].active.begin(), regions[id].active.end()),
                      static_cast<int>(id));
  for (size_t id = 0; id < regions.size(); ++id) {
    const index::Region& r = regions[id];
    for (size_t fi = 0; fi < r.facets.size(); ++fi) {
      const int j = r.facets[fi];
      if (j >= m) continue;
      int across = r.facet_neighbor[fi];
      if (across < 0) across = region_across_most(r, static_cast<int>(fi), point_query);
      if (across < 0) continue;
      int first = -1, swapped = -1;
      c_move_rule(by_active, r.active, j, nz, &first, &swapped);
      if (across != first) all->add(id, j, across);
      if (across != swapped) essential->add(id, j, across);
    }
  }
}  // both sorted: regions, then rows, ascending

index::Result<LeastDistance> least_distance(const index::CondensedMpqp& q) {
  const int nz = q.num_decisions(), m = q.num_constraints();
  const Eigen::LLT<Eigen::MatrixXd> llt(q.H);
  if (llt.info() != Eigen::Success)
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "the store's QP Hessian is not positive definite");
  const Eigen::MatrixXd R = llt.matrixU();
  const Eigen::MatrixXd Rinv =
      R.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(nz, nz));
  const Eigen::MatrixXd HinvF = llt.solve(q.F);
  LeastDistance t;
  t.M = q.G * Rinv;
  t.D = q.S + q.G * HinvF;
  t.mnorm.resize(m);
  t.mnorm2.resize(m);
  for (int i = 0; i < m; ++i) {
    t.mnorm2(i) = t.M.row(i).squaredNorm();
    t.mnorm(i) = t.mnorm2(i) > 0 ? std::sqrt(t.mnorm2(i)) : 1.0;
    if (t.mnorm2(i) == 0) t.mnorm2(i) = 1.0;
  }
  t.Zu = Rinv.topRows(3);
  t.W = t.M * t.M.transpose();
  t.Zx = -HinvF.topRows(3);
  return t;
}

// One fixed-size record a region: the mask of its active rows (abytes),
// then the mask of its facet rows among the constraint rows. X's rows are
// left out (session 28): a state is clipped into X before it is located,
// where no row of X is violated, so none is ever a region's most violated
// facet or decides its test (the clipped state's re-test at itself is
// within FMPC_LIB_TOL of X by the entry check), and a byte a region is
// saved.
index::Result<std::vector<uint8_t>> region_records(const index::ExplicitMpc& mpc, int abytes,
                                                   int fbytes) {
  const int m = mpc.mpqp().num_constraints();
  const auto& regions = mpc.regions();
  std::vector<uint8_t> records(regions.size() * static_cast<size_t>(abytes + fbytes), 0);
  for (size_t id = 0; id < regions.size(); ++id) {
    const index::Region& r = regions[id];
    uint8_t* rec = &records[id * static_cast<size_t>(abytes + fbytes)];
    for (int a : r.active) rec[a / 8] |= static_cast<uint8_t>(1u << (a % 8));
    for (int f : r.facets) {
      if (f < m) rec[abytes + f / 8] |= static_cast<uint8_t>(1u << (f % 8));
    }
  }
  return records;
}

// The region ids ordered by their active masks read as numbers, the highest
// byte first (the order fmpc_find searches in).
std::vector<uint16_t> mask_order(const std::vector<uint8_t>& records, int abytes, int rec) {
  std::vector<uint16_t> order(records.size() / static_cast<size_t>(rec));
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<uint16_t>(i);
  auto key = [&](uint16_t id, int byte) { return records[id * static_cast<size_t>(rec) + byte]; };
  std::sort(order.begin(), order.end(), [&](uint16_t a, uint16_t b) {
    for (int i = abytes - 1; i >= 0; --i) {
      if (key(a, i) != key(b, i)) return key(a, i) < key(b, i);
    }
    return false;
  });
  return order;
}

std::size_t occupancy_cell(const std::array<uint16_t, 6>& q) {
  std::size_t cell = 0;
  for (int d = 0; d < 6; ++d) {
    cell = cell * kNearOccupancy + ((static_cast<uint32_t>(q[d]) * kNearOccupancy) >> 16);
  }
  return cell;
}

// The leaves under node `node` of a heap-ordered tree of `leaves` leaves
// (nodes 1 .. leaves - 1 cut, leaves .. 2 leaves - 1 are leaves).
int leaves_under(std::size_t node, int leaves) {
  const std::size_t n = static_cast<std::size_t>(leaves);
  int count = 0;
  for (std::size_t lo = node, hi = node; lo <= hi && lo < 2 * n; lo *= 2, hi = 2 * hi + 1) {
    if (hi >= n) count += static_cast<int>(std::min(hi, 2 * n - 1) - std::max(lo, n) + 1);
    if (lo >= n) break;
    hi = std::min(hi, n - 1);  // only the nodes that cut have children
  }
  return count;
}

// Splits order[begin, end) at node `node` in proportion to the leaves under
// each child, along the axis of widest spread, the cut midway between the
// two sides' nearest points. Equal coordinates go one way (median_cut.hpp),
// so where a run of them straddles that rank, the axis whose cut lands
// nearest it is taken instead: a side given more centres than leaves loses
// the extra ones as starts (with the widest axis always, 852 more of the
// paper store's centres started outside their own region).
void near_split(const std::vector<std::array<uint16_t, 6>>& q, const std::vector<int>& ids,
                std::vector<int>& order, int begin, int end, std::size_t node, NearTree* t) {
  if (node >= static_cast<std::size_t>(t->leaves)) {
    // The medoid of the leaf's points (least sum of squared distances).
    int best = -1;
    double least = 0.0;
    for (int a = begin; a < end; ++a) {
      double sum = 0.0;
      for (int b = begin; b < end; ++b) {
        for (int d = 0; d < 6; ++d) {
          const double e = static_cast<double>(q[order[a]][d]) - q[order[b]][d];
          sum += e * e;
        }
      }
      if (best < 0 || sum < least) least = sum, best = order[a];
    }
    const std::size_t leaf = node - static_cast<std::size_t>(t->leaves);
    t->leaf[leaf] = best < 0 ? 0xFFFF : static_cast<uint16_t>(ids[best]);
    return;
  }
  const long long left = leaves_under(2 * node, t->leaves);
  const int target = begin + static_cast<int>((end - begin) * left / leaves_under(node, t->leaves));
  int dim = index::widest_axis(order, begin, end, 6, [&](int p, int d) { return int{q[p][d]}; });
  int mid = index::rank_cut(order, begin, end, target, [&](int p) { return q[p][dim]; });
  if (mid != target) {  // a run of equal coordinates straddles the rank
    int best = dim, off = std::abs(mid - target);
    for (int d = 0; d < 6 && off > 0; ++d) {
      const int m = index::rank_cut(order, begin, end, target, [&](int p) { return q[p][d]; });
      if (std::abs(m - target) < off) off = std::abs(m - target), best = d;
    }
    dim = best;
    mid = index::rank_cut(order, begin, end, target, [&](int p) { return q[p][dim]; });
  }
  // With nothing on the right (every point shares the coordinate), the cut
  // is the top: a query there finds an empty leaf and no start.
  int cut = mid < end ? q[order[mid]][dim] : 65535;
  if (mid < end && mid > begin) {
    const int below = q[order[mid - 1]][dim];
    cut = below + (cut - below + 1) / 2;
  }
  t->cut[node] = static_cast<uint16_t>(cut);
  t->dim[node] = static_cast<uint8_t>(dim);
  near_split(q, ids, order, begin, mid, 2 * node, t);
  near_split(q, ids, order, mid, end, 2 * node + 1, t);
}

NearTree near_tree(const std::vector<index::InteriorPoint>& centres, const Eigen::VectorXd& lo,
                   const Eigen::VectorXd& hi) {
  NearTree t;
  t.scale = 65535.0 * (hi - lo).cwiseMax(1e-300).cwiseInverse();
  std::vector<std::array<uint16_t, 6>> q;
  std::vector<int> ids;
  for (int id = 0; id < static_cast<int>(centres.size()); ++id) {
    if (centres[id].radius <= 0.0) continue;
    q.push_back(near_quantize(t, lo, centres[id].x));
    ids.push_back(id);
  }
  const int n = static_cast<int>(q.size());
  t.leaves =
      std::max(1, (n + kNearLeafPoints - 1) / kNearLeafPoints * (100 + kNearSpareLeaves) / 100);
  while ((1LL << t.depth) < t.leaves) ++t.depth;
  t.cut.assign(static_cast<std::size_t>(t.leaves), 0);
  t.dim.assign(static_cast<std::size_t>(t.leaves), 0);
  t.leaf.assign(static_cast<std::size_t>(t.leaves), 0xFFFF);
  t.point.assign(3 * centres.size(), 0);
  std::size_t cells = 1;
  for (int d = 0; d < 6; ++d) cells *= kNearOccupancy;
  t.occupied.assign((cells + 7) / 8, 0);
  for (const auto& p : q)
    t.occupied[occupancy_cell(p) / 8] |= static_cast<uint8_t>(1u << (occupancy_cell(p) % 8));
  for (int k = 0; k < n; ++k) {
    for (int d = 0; d < 6; ++d)
      t.point[3 * ids[k] + d / 2] |= static_cast<uint8_t>((q[k][d] >> 12) << (4 * (d % 2)));
  }
  std::vector<int> order(n);
  for (int k = 0; k < n; ++k) order[k] = k;
  near_split(q, ids, order, 0, n, 1, &t);
  return t;
}

// The seed grid of unhinted walks: per cell of the box [lo, hi] (cells per
// axis, scale = cells / (hi - lo)), the region holding its centre; a centre
// outside the feasible set takes the region met first on the way towards
// the centre of X.
std::vector<uint16_t> seed_grid(const index::Locator& locator, const Eigen::VectorXd& lo,
                                const Eigen::VectorXd& hi, const Eigen::VectorXd& scale,
                                int cells) {
  long long total = 1;
  for (int i = 0; i < index::kStateDim; ++i) total *= cells;
  std::vector<uint16_t> grid(static_cast<size_t>(total));
  for (long long id = 0; id < total; ++id) {
    long long rest = id;
    index::StateVector x;
    for (int i = index::kStateDim - 1; i >= 0; --i) {
      const int c = static_cast<int>(rest % cells);
      rest /= cells;
      x(i) = lo(i) + (c + 0.5) / scale(i);
    }
    const index::StateVector mid = 0.5 * (lo + hi);
    int r = -1;
    for (int k = 0; k <= 10 && r < 0; ++k) r = locator.locate(mid + (1.0 - 0.1 * k) * (x - mid));
    grid[static_cast<size_t>(id)] = static_cast<uint16_t>(std::max(0, r));
  }
  return grid;
}

// The region with no active row, and its facet values at the constraint
// rows (the walk's units: (M_j u - d_j) / |M_j| at u = 0) as rows a x + b.
HubRows hub_rows(const index::ExplicitMpc& mpc, const LeastDistance& qp, const Eigen::VectorXd& w,
                 const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
  HubRows hub;
  for (int id = 0; id < mpc.num_regions() && hub.region < 0; ++id) {
    if (mpc.region(id).active.empty()) hub.region = id;
  }
  if (hub.region < 0) return hub;
  const int m = static_cast<int>(w.size());
  for (int j : mpc.region(hub.region).facets) {
    if (j < m) hub.row.push_back(static_cast<uint8_t>(j));
  }
  const auto n = static_cast<Eigen::Index>(hub.row.size());
  hub.a.resize(n, index::kStateDim);
  hub.b.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int j = hub.row[static_cast<std::size_t>(i)];
    hub.a.row(i) = -qp.D.row(j) / qp.mnorm(j);
    hub.b(i) = -w(j) / qp.mnorm(j);
  }
  const Eigen::VectorXd x_max = lo.cwiseAbs().cwiseMax(hi.cwiseAbs());
  for (Eigen::Index i = 0; i < n; ++i)
    hub.scale = std::max(hub.scale, std::abs(hub.b(i)) + hub.a.row(i).cwiseAbs().dot(x_max));
  return hub;
}

// Fails unless the store fits the C tables' types and X is a box.
index::Status exportable(const index::ExplicitMpc& mpc) {
  using index::ErrorCode;
  const index::CondensedMpqp& q = mpc.mpqp();
  const int nz = q.num_decisions(), m = q.num_constraints(), xrows = q.domain.rows();
  if (m > 255 || nz > 255 || m + xrows > 255)
    return index::make_error(ErrorCode::kInvalidArgument,
                             "the store has more than 255 rows or decisions; the C tables use "
                             "8-bit row ids");
  if (mpc.regions().size() > 65535)
    return index::make_error(ErrorCode::kInvalidArgument,
                             "the store has more than 65,535 regions; the C seed grid uses "
                             "16-bit region ids");
  if (mpc.regions().empty())
    return index::make_error(ErrorCode::kInvalidArgument, "the store has no regions");
  for (int i = 0; i < xrows; ++i) {
    int axes = 0;
    for (int j = 0; j < index::kStateDim; ++j) axes += q.domain.H(i, j) != 0.0;
    if (axes != 1)
      return index::make_error(ErrorCode::kUnsupported, "the C export needs X to be a box");
  }
  return index::Ok{};
}

}  // namespace

index::Result<CTables> analyse_store(const index::ExplicitMpc& mpc) {
  if (auto ok = exportable(mpc); !ok) return ok.error();
  const index::CondensedMpqp& q = mpc.mpqp();
  CTables t;
  t.nz = q.num_decisions();
  t.m = q.num_constraints();
  t.xrows = q.domain.rows();
  auto ld = least_distance(q);
  if (!ld) return ld.error();
  t.qp = std::move(ld).value();
  t.abytes = (t.m + 7) / 8;
  t.fbytes = (t.m + 7) / 8;
  auto records = region_records(mpc, t.abytes, t.fbytes);
  if (!records) return records.error();
  t.records = std::move(records).value();
  t.by_mask = mask_order(t.records, t.abytes, t.abytes + t.fbytes);
  q.domain.axis_bounds(&t.lo, &t.hi);
  t.scale.resize(index::kStateDim);
  for (int i = 0; i < index::kStateDim; ++i) t.scale(i) = kGridCells / (t.hi(i) - t.lo(i));
  // The regions' Chebyshev centres (an LP each), for K's probes and the
  // start beside x.
  t.centres = index::region_centres(mpc);
  const std::vector<index::InteriorPoint>& centres = t.centres;
  std::vector<index::StateVector> interior(centres.size(), index::StateVector::Constant(NAN));
  for (size_t r = 0; r < centres.size(); ++r) {
    if (centres[r].radius > 0) interior[r] = centres[r].x;
  }
  const auto k_rows = index::feasible_set_rows(mpc, interior);
  t.KH.resize(static_cast<Eigen::Index>(k_rows.size()), index::kStateDim);
  t.Kh.resize(static_cast<Eigen::Index>(k_rows.size()));
  for (size_t i = 0; i < k_rows.size(); ++i) {
    t.KH.row(static_cast<Eigen::Index>(i)) = k_rows[i].head<index::kStateDim>();
    t.Kh(static_cast<Eigen::Index>(i)) = k_rows[i](index::kStateDim);
  }
  const auto point_query = index::make_locator(index::kDefaultLocator, mpc);
  t.grid = seed_grid(*point_query, t.lo, t.hi, t.scale, kGridCells);
  t.near = near_tree(centres, t.lo, t.hi);
  walk_exceptions(mpc, *point_query, &t.essential, &t.all);
  t.hub = hub_rows(mpc, t.qp, q.w, t.lo, t.hi);
  t.ctz8.assign(256, 0);
  for (int v = 1; v < 256; ++v) {
    while (!((v >> t.ctz8[v]) & 1)) ++t.ctz8[v];
  }
  for (int id = 0; id < mpc.num_regions(); ++id) {
    const auto& facets = mpc.region(id).facets;
    const auto rows = std::count_if(facets.begin(), facets.end(), [&](int f) { return f < t.m; });
    t.facet_rows = std::max(t.facet_rows, static_cast<int>(rows));
  }
  return t;
}

namespace {

// The least pivot of the runtime's Cholesky of W_AA (fmpc_factor), in float
// from W rounded to float, in the runtime's order, relative to
// pivot_tol |M_j|^2; at the first pivot at or below that, its value (the
// runtime gives up there).
double float_pivot_margin(const LeastDistance& qp, std::span<const int> active, double pivot_tol) {
  const int k = static_cast<int>(active.size());
  std::vector<float> L(static_cast<std::size_t>(k * k), 0.0f);
  double least = INFINITY;
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j <= i; ++j) {
      float v = static_cast<float>(qp.W(active[i], active[j]));
      for (int l = 0; l < j; ++l) {
        const float p =
            L[static_cast<std::size_t>(i * k + l)] * L[static_cast<std::size_t>(j * k + l)];
        v = v - p;
      }
      if (i == j) {
        const float tol = static_cast<float>(pivot_tol) * static_cast<float>(qp.mnorm2(active[i]));
        least = std::min(least, static_cast<double>(v) / tol);
        if (!(v > tol)) return least;
        L[static_cast<std::size_t>(i * k + i)] = std::sqrt(v);
      } else {
        L[static_cast<std::size_t>(i * k + j)] = v / L[static_cast<std::size_t>(j * k + j)];
      }
    }
  }
  return least;
}

}  // namespace

StoredRegions float_unfactorable(const index::ExplicitMpc& mpc, const LeastDistance& qp,
                                 double pivot_tol,
                                 const std::vector<index::InteriorPoint>& centres) {
  StoredRegions out;
  std::vector<int> ids;
  for (int r = 0; r < mpc.num_regions(); ++r) {
    const index::Region region = mpc.region(r);
    if (region.active.empty() || !(centres[static_cast<std::size_t>(r)].radius > 0)) continue;
    if (float_pivot_margin(qp, region.active, pivot_tol) < kStoredPivotMargin) ids.push_back(r);
  }
  int entries = 0;
  for (int r : ids) entries += static_cast<int>(mpc.region(r).facets.size());
  const auto n = static_cast<Eigen::Index>(ids.size());
  constexpr int kF = index::kInputDim * index::kStateDim;
  out.centre.resize(n, index::kStateDim);
  out.box.resize(n, 2 * index::kStateDim);
  out.law.resize(n, index::kInputDim + 2 * kF);
  out.a.resize(entries, index::kStateDim);
  out.a_lo.resize(entries, index::kStateDim);
  out.b.resize(entries);
  out.b_lo.resize(entries);
  // A value as float's hi and the float nearest the rest.
  auto hi = [](double v) { return index::rounded_to_float(v); };
  auto lo = [&](double v) { return hi(v - hi(v)); };
  out.first.push_back(0);
  int e = 0;
  for (Eigen::Index s = 0; s < n; ++s) {
    const int r = ids[static_cast<std::size_t>(s)];
    const index::Region region = mpc.region(r);
    // The centre as the runtime holds it (rounded to float), so that the
    // values at it are exact for the runtime's x - c.
    const index::StateVector c = index::rounded_to_float(centres[static_cast<std::size_t>(r)].x);
    out.id.push_back(static_cast<uint16_t>(r));
    const int k = static_cast<int>(region.active.size());
    out.fewest_active = s == 0 ? k : std::min(out.fewest_active, k);
    out.centre.row(s) = c.transpose();
    // The box widened by a little more than float's rounding of its
    // corners (and of x), so that no state the region holds falls outside.
    for (int i = 0; i < index::kStateDim; ++i) {
      const double pad = 1e-6 * (1.0 + std::abs(region.lower(i)) + std::abs(region.upper(i)));
      out.box(s, i) = region.lower(i) - pad;
      out.box(s, index::kStateDim + i) = region.upper(i) + pad;
    }
    const index::InputVector vc = region.first_move(c);
    for (int i = 0; i < index::kInputDim; ++i) {
      out.law(s, i) = vc(i);
      for (int j = 0; j < index::kStateDim; ++j) {
        out.law(s, index::kInputDim + i * index::kStateDim + j) = hi(region.F(i, j));
        out.law(s, index::kInputDim + kF + i * index::kStateDim + j) = lo(region.F(i, j));
      }
    }
    for (Eigen::Index f = 0; f < region.H.rows(); ++f, ++e) {
      out.row.push_back(static_cast<uint8_t>(region.facets[static_cast<std::size_t>(f)]));
      for (int j = 0; j < index::kStateDim; ++j) {
        out.a(e, j) = hi(region.H(f, j));
        out.a_lo(e, j) = lo(region.H(f, j));
      }
      const double b = region.H.row(f).dot(c) - region.h(f);
      out.b(e) = hi(b);
      out.b_lo(e) = lo(b);
    }
    out.first.push_back(static_cast<uint16_t>(e));
  }
  return out;
}

int near_coordinate(const NearTree& t, int region, int d) {
  return (((t.point[3 * region + d / 2] >> (4 * (d % 2))) & 15) << 4) | 8;
}

std::array<uint16_t, 6> near_quantize(const NearTree& t, const Eigen::VectorXd& lo,
                                      const Eigen::Ref<const Eigen::VectorXd>& x) {
  std::array<uint16_t, 6> q;
  for (int d = 0; d < 6; ++d) {
    // In float, step by step as the runtime's fmpc_seed_beside (volatile:
    // no fused or wider arithmetic), in both precisions.
    volatile float v = static_cast<float>(x(d)) - static_cast<float>(lo(d));
    v = v * static_cast<float>(t.scale(d));
    const float c = std::clamp(static_cast<float>(v), 0.0f, 65535.0f);
    volatile float h = c + 0.5f;
    q[d] = static_cast<uint16_t>(h);
  }
  return q;
}

int near_seed(const NearTree& t, const Eigen::VectorXd& lo,
              const Eigen::Ref<const Eigen::VectorXd>& x) {
  if (t.leaf.empty()) return -1;
  const std::array<uint16_t, 6> q = near_quantize(t, lo, x);
  const std::size_t cell = occupancy_cell(q);
  if (!((t.occupied[cell / 8] >> (cell % 8)) & 1)) return -1;
  const std::size_t leaves = static_cast<std::size_t>(t.leaves);
  std::size_t node = 1;
  while (node < leaves) node = 2 * node + (q[t.dim[node]] >= t.cut[node] ? 1 : 0);
  const std::size_t leaf = node - leaves;
  const int r = t.leaf[leaf];
  if (r == 0xFFFF) return -1;
  int dist2 = 0;
  for (int d = 0; d < 6; ++d) {
    const int e = (q[d] >> 8) - near_coordinate(t, r, d);
    dist2 += e * e;
  }
  return dist2 <= kNearDistance * kNearDistance ? r : -1;
}

SparseRows sparse_rows(const Eigen::MatrixXd& m) {
  SparseRows out;
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      if (m(i, j) == 0.0) continue;
      out.col.push_back(static_cast<uint8_t>(j));
      out.val.push_back(m(i, j));
    }
    out.first.push_back(static_cast<uint16_t>(out.col.size()));
  }
  return out;
}

ExceptionLayout exception_layout(const std::vector<uint32_t>& keys, int regions) {
  // first[r]: region r's first entry (keys are sorted by region).
  std::vector<uint32_t> first(static_cast<std::size_t>(regions) + 1, 0);
  for (uint32_t key : keys) ++first[key / 256u + 1];
  for (int r = 0; r < regions; ++r) first[r + 1] += first[r];
  ExceptionLayout t;
  for (int block = 16; block >= 1; block /= 2) {
    bool fits = true;
    for (int r = 0; r <= regions && fits; ++r) fits = first[r] - first[r - r % block] <= 255u;
    if (!fits) continue;
    t.block = block;
    for (int r = 0; r < regions; r += block) t.base.push_back(first[r]);
    t.base.push_back(first[regions]);
    // One offset more than regions: the end of the last region's run.
    for (int r = 0; r <= regions; ++r)
      t.offset.push_back(static_cast<uint8_t>(first[r] - first[r - r % block]));
    break;
  }
  for (uint32_t key : keys) t.row.push_back(static_cast<uint8_t>(key % 256u));
  return t;
}

std::size_t ExceptionLayout::bytes() const {
  return 4 * base.size() + offset.size() + 3 * row.size();
}

}  // namespace flatmpc::codegen::internal
