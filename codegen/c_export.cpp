#include "flatmpc/codegen/c_export.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <span>
#include <sstream>

#include "flatmpc/codegen/worst_case.hpp"
#include "flatmpc/index/atomic_file.hpp"
#include "flatmpc/index/checksum_text.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/move_rule.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/region_points.hpp"

namespace flatmpc::codegen {
namespace {

#include "c_runtime.inc"

// Tolerances of the generated code, per precision (docs/embedded.md).
struct Tolerances {
  const char* pivot;   // dependency test of the Gram matrix (relative)
  const char* primal;  // violation that makes the QP add a row (scaled)
  const char* hold;    // a region holds x when no facet is violated by more
  const char* loose;   // else the least violated region within this answers
  const char* tight;   // a row this close to its bound at the QP's optimum may be active
  const char* steer;   // a walk step violated by more than this skips refinement
  int refine;          // steps of iterative refinement of each KKT solve
  // Beyond a supporting half-space of the feasible set by more than this,
  // x is outside without a QP (well above loose: at a sharp corner a region
  // can hold x loosely although x is beyond such a plane by a little more).
  const char* outside;
};
constexpr Tolerances kDoubleTol{"1e-12", "1e-10", "0.0", "1e-7", "1e-7", "1e-2", 1, "1e-5"};
constexpr Tolerances kFloatTol{"1e-6f", "1e-5f", "0.0f", "1e-7f", "1e-3f", "1e-2f", 2, "1e-5f"};

class Writer {
 public:
  explicit Writer(Precision p) : float_(p == Precision::kFloat) {}
  std::string real(double v) const {
    char buf[40];
    if (float_) {
      std::snprintf(buf, sizeof buf, "%.9gf", v);
    } else {
      std::snprintf(buf, sizeof buf, "%.17g", v);
    }
    std::string s = buf;
    // A literal like 1f is not C: give it a decimal point.
    if (s.find_first_of(".eEn") == std::string::npos)
      s.insert(float_ ? s.size() - 1 : s.size(), ".0");
    return s;
  }
  template <class Matrix>
  void reals(std::ostringstream& o, const char* name, const Matrix& m) {
    bytes_ += static_cast<std::size_t>(std::max<Eigen::Index>(1, m.size())) * (float_ ? 4 : 8);
    o << "static const fmpc_real " << name << "[" << std::max<Eigen::Index>(1, m.size()) << "] = {";
    int n = 0;
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      for (Eigen::Index j = 0; j < m.cols(); ++j) {
        o << (n++ % 6 == 0 ? "\n  " : " ") << real(m(i, j)) << ",";
      }
    }
    if (m.size() == 0) o << "0";
    o << "\n};\n";
  }
  template <class T>
  void integers(std::ostringstream& o, const char* type, const char* name,
                const std::vector<T>& v) {
    bytes_ += std::max<size_t>(1, v.size()) * sizeof(T);
    o << "static const " << type << " " << name << "[" << std::max<size_t>(1, v.size()) << "] = {";
    for (size_t i = 0; i < v.size(); ++i) o << (i % 16 == 0 ? "\n  " : " ") << +v[i] << ",";
    if (v.empty()) o << "0";
    o << "\n};\n";
  }
  // Bytes of the tables written so far.
  std::size_t table_bytes() const { return bytes_; }

 private:
  bool float_;
  std::size_t bytes_ = 0;
};

// Supporting half-spaces of the feasible set K (convex: the projection of
// {(x, z) : G z <= w + S x}), a x <= b with |a| = 1, taken from the facets
// of regions that lie on its boundary: no region across by the move rule,
// and the QP infeasible just beyond a point well inside the facet (where a
// ray from the region's Chebyshev centre leaves through it, every other row
// 1e-5 away). A flat piece of K's boundary spans a supporting hyperplane, so
// each half-space holds K whole; a facet of K that no probe finds only
// leaves some outside states to the QP. Duplicates (to 1e-9) are merged.
std::vector<Eigen::Matrix<double, 1, index::kStateDim + 1>> feasible_set_rows(
    const index::ExplicitMpc& mpc) {
  const index::CondensedMpqp& q = mpc.mpqp();
  auto qp = index::DenseQpSolver::create(q.H, q.G);
  std::vector<Eigen::Matrix<double, 1, index::kStateDim + 1>> rows;
  if (!qp) return rows;
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  for (int id = 0; id < mpc.num_regions(); ++id) {
    const index::Region r = mpc.region(id);
    const index::InteriorPoint& ball = centres[static_cast<std::size_t>(id)];
    if (!(ball.radius > 0)) continue;
    const Eigen::VectorXd slack = r.h - r.H * ball.x;
    for (size_t fi = 0; fi < r.facets.size(); ++fi) {
      const Eigen::Index f = static_cast<Eigen::Index>(fi);
      if (r.facets[fi] >= q.num_constraints() || r.facet_neighbor[fi] >= 0) continue;
      const Eigen::Matrix<double, 1, index::kStateDim> a = r.H.row(f);
      bool found = false;
      index::StateVector foot;
      for (int t = -1; t < 2 * index::kStateDim && !found; ++t) {
        index::StateVector dir = a.transpose();
        if (t >= 0) dir(t / 2) += t % 2 ? -0.5 : 0.5;
        double best_t = INFINITY;
        const int best = index::first_row_hit(r.H * dir, slack, &best_t);
        if (best != f || !std::isfinite(best_t)) continue;
        foot = ball.x + best_t * dir;
        const Eigen::VectorXd room = r.h - r.H * foot;
        found = true;
        for (Eigen::Index k = 0; k < room.size(); ++k) {
          if (k != f && room(k) < 1e-5) found = false;
        }
      }
      if (!found) continue;
      const index::StateVector beyond = foot + 1e-6 * a.transpose();
      if (qp.value().solve(q.F * beyond, q.w + q.S * beyond) != index::QpOutcome::kInfeasible)
        continue;
      Eigen::Matrix<double, 1, index::kStateDim + 1> row;
      row << a, r.h(f);
      bool seen = false;
      for (const auto& e : rows) seen = seen || (e - row).cwiseAbs().maxCoeff() < 1e-9;
      if (!seen) rows.push_back(row);
    }
  }
  return rows;
}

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

// The walk's exceptions: the facets (region, row) where the move rule names
// no region, or one that is not across, while a region lies just beyond the
// facet. At a degenerate facet the region across differs by more than one
// row, and without the exception the walk stops there and the QP must
// answer. Sorted keys region * 256 + row, with the region across. Two sets:
// against the move rule with the swap search (essential), and against the
// rule without it (all: the C then needs no swap search, which costs a
// binary search per active row on every add that fails).
struct WalkExceptions {
  std::vector<uint32_t> keys;
  std::vector<uint16_t> across;
  void add(size_t region, int row, int to) {
    keys.push_back(static_cast<uint32_t>(region) * 256u + static_cast<uint32_t>(row));
    across.push_back(static_cast<uint16_t>(to));
  }
};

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

// Flash of the C runtime's code on a Cortex-M4 (Thumb-2, -O2), beside its
// tables: about 9 KiB measured with arm-none-eabi-gcc 12.2; the budget
// counts 16 KiB.
constexpr std::size_t kCodeBytes = 16 * 1024;

// Cells per axis of the seed grid: 5^6 = 15,625 cells (31 KiB of flash).
constexpr int kGridCells = 5;

// The QP in least-distance form (as index::DenseQpSolver): H = R'R,
// z = R^-1 u - H^-1 F x, and G z <= w + S x  <=>  M u <= w + D x with
// M = G R^-1, D = S + G H^-1 F; W = M M'; the first move v = Zu u + Zx x.
struct LeastDistance {
  Eigen::MatrixXd M, D, W, Zu, Zx;
  Eigen::VectorXd mnorm, mnorm2;  // |M_i| and |M_i|^2 (1 for a zero row)
};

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
// then the mask of its facet rows.
index::Result<std::vector<uint8_t>> region_records(const index::ExplicitMpc& mpc, int abytes,
                                                   int fbytes) {
  const auto& regions = mpc.regions();
  std::vector<uint8_t> records(regions.size() * static_cast<size_t>(abytes + fbytes), 0);
  for (size_t id = 0; id < regions.size(); ++id) {
    const index::Region& r = regions[id];
    uint8_t* rec = &records[id * static_cast<size_t>(abytes + fbytes)];
    for (int a : r.active) rec[a / 8] |= static_cast<uint8_t>(1u << (a % 8));
    for (int f : r.facets) rec[abytes + f / 8] |= static_cast<uint8_t>(1u << (f % 8));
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

// X as box rows: row i is Xsign[i] * x[Xaxis[i]] <= Xh[i].
void write_box(const index::Polytope& X, Writer& w, std::ostringstream& c) {
  const int rows = X.rows();
  std::vector<uint8_t> axis(rows);
  Eigen::VectorXd sign(rows);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < index::kStateDim; ++j) {
      if (X.H(i, j) != 0.0) {
        axis[i] = static_cast<uint8_t>(j);
        sign(i) = X.H(i, j);
      }
    }
  }
  c << "/* The parameter set X, a box: row i is Xsign[i] * x[Xaxis[i]] <= Xh[i]. */\n";
  w.integers(c, "uint8_t", "fmpc_Xaxis", axis);
  w.reals(c, "fmpc_Xsign", sign);
  w.reals(c, "fmpc_Xh", X.h);
}

// The supporting half-spaces of the feasible set (feasible_set_rows).
// Returns their number.
int write_feasible_set(const index::ExplicitMpc& mpc, Writer& w, std::ostringstream& c) {
  const auto k_rows = feasible_set_rows(mpc);
  Eigen::MatrixXd KH(k_rows.size(), index::kStateDim);
  Eigen::VectorXd Kh(k_rows.size());
  for (size_t i = 0; i < k_rows.size(); ++i) {
    KH.row(static_cast<Eigen::Index>(i)) = k_rows[i].head<index::kStateDim>();
    Kh(static_cast<Eigen::Index>(i)) = k_rows[i](index::kStateDim);
  }
  c << "/* Supporting half-spaces of the feasible set: KH x <= Kh (unit rows). */\n"
    << "#define FMPC_KROWS " << k_rows.size() << "\n";
  w.reals(c, "fmpc_KH", KH);
  w.reals(c, "fmpc_Kh", Kh);
  return static_cast<int>(k_rows.size());
}

// The walk's exceptions, as many as the flash budget takes after the tables
// written so far: all of them (no swap search), else the essential ones, or
// as many of them as fit (those of the lowest region ids: a subset still
// sorted), with the swap search (docs/embedded.md). Fills out's counts.
void write_walk_exceptions(const WalkExceptions& essential, const WalkExceptions& all,
                           std::size_t budget, Writer& w, std::ostringstream& c, CExport* out) {
  const std::size_t entry = sizeof(uint32_t) + sizeof(uint16_t);
  const std::size_t base = w.table_bytes() + kCodeBytes;
  const std::size_t room = budget > base ? (budget - base) / entry : 0;
  const bool swap_search = all.keys.size() > room;
  const WalkExceptions& chosen = swap_search ? essential : all;
  const std::size_t kept = std::min(room, chosen.keys.size());
  const std::vector<uint32_t> keys(chosen.keys.begin(), chosen.keys.begin() + kept);
  const std::vector<uint16_t> across(chosen.across.begin(), chosen.across.begin() + kept);
  c << "/* The walk's exceptions: facets (key region * 256 + row) where the move\n"
       "   rule names no region across, or the wrong one; the region across. */\n"
    << "#define FMPC_EXCEPTIONS " << keys.size() << "\n"
    << "#define FMPC_SWAP_SEARCH " << (swap_search ? 1 : 0) << "\n";
  w.integers(c, "uint32_t", "fmpc_exc_key", keys);
  w.integers(c, "uint16_t", "fmpc_exc_across", across);
  out->exceptions = static_cast<int>(keys.size());
  out->exceptions_left_out = static_cast<int>(chosen.keys.size() - keys.size());
  out->swap_search = swap_search;
}

// The precision's maths functions, its tolerances, and the loop limits the
// stated worst case is derived from (worst_case.hpp).
void write_tuning(bool is_float, const Tolerances& tol, std::ostringstream& c) {
  c << (is_float ? "#define FMPC_SQRT sqrtf\n#define FMPC_SIN sinf\n#define FMPC_COS cosf\n"
                   "#define FMPC_ASIN asinf\n#define FMPC_ATAN atanf\n"
                 : "#define FMPC_SQRT sqrt\n#define FMPC_SIN sin\n#define FMPC_COS cos\n"
                   "#define FMPC_ASIN asin\n#define FMPC_ATAN atan\n")
    << "#define FMPC_PIVOT_TOL " << tol.pivot << "\n#define FMPC_PRIMAL_TOL " << tol.primal
    << "\n#define FMPC_HOLD_TOL " << tol.hold << "\n#define FMPC_LOOSE_TOL " << tol.loose
    << "\n#define FMPC_TIGHT_TOL " << tol.tight << "\n#define FMPC_STEER_TOL " << tol.steer
    << "\n#define FMPC_REFINE " << tol.refine << "\n"
    << "#define FMPC_MAX_WALK " << kMaxWalk << "\n#define FMPC_MAX_QP_ITER " << kMaxQpIterations
    << "\n#define FMPC_MAX_TIGHT " << kMaxTight << "\n#define FMPC_MAX_DETOURS " << kMaxDetours
    << "\n#define FMPC_NEAREST " << kNearest << "\n\n";
}

// The worst case over every state (worst_case.hpp) and the stack of the
// deepest call chain: fmpc_kkt and fmpc_rhs of the runtime, four KKT
// states live at once (evaluate, locate, the subset search, a test).
void state_bounds(const index::ExplicitMpc& mpc, int krows, bool is_float, CExport* out) {
  const int nz = mpc.mpqp().num_decisions(), m = mpc.mpqp().num_constraints();
  int facet_rows = 0;
  for (int id = 0; id < mpc.num_regions(); ++id) {
    facet_rows = std::max(facet_rows, static_cast<int>(mpc.region(id).facets.size()));
  }
  out->worst_case = worst_case(m, nz, facet_rows, krows, out->swap_search);
  const std::size_t real = is_float ? sizeof(float) : sizeof(double);
  const std::size_t kkt = 4 + nz + (nz * nz + 2 * nz) * real;
  const std::size_t rhs = sizeof(void*) + m * (real + 1);
  out->ram_estimate = 4 * kkt + rhs + 1024;
}

// The header: the interface, and which store, problem and precision.
std::string header_text(const index::ExplicitMpc& mpc, const std::string& store_name,
                        const char* checksum, bool is_float, const WorstCase& worst) {
  const index::Model& model = mpc.problem().model;
  const int nz = mpc.mpqp().num_decisions(), m = mpc.mpqp().num_constraints();
  std::ostringstream h;
  h << "/* flatmpc_controller.h: the explicit MPC law of a flatmpc store, as C99.\n"
    << " * Generated by `flatmpc export`; do not edit.\n"
    << " *   store: " << store_name << " (checksum " << checksum << ", " << mpc.regions().size()
    << " regions)\n"
    << " *   problem: Np = " << mpc.problem().mpc.Np << ", " << nz << " decisions, " << m
    << " constraint rows, Ts = " << model.Ts << " s, g = " << model.g << ", Tmax = " << model.Tmax
    << ", eps_max = " << model.eps_max << "\n"
    << " *   precision: " << (is_float ? "float" : "double") << "\n"
    << " * Reentrant; no heap, no recursion, no mutable globals; tables are static\n"
    << " * const. Needs <math.h> (sqrt, sin, cos, asin, atan) and <stdint.h>.\n"
    << " * Worst case over every state, by construction (loop limits times\n"
    << " * per-step costs, STM32F405 -O2 float; docs/embedded.md): at most " << worst.instructions
    << "\n * instructions, " << worst.depth << " walk steps, " << worst.kkt_solves
    << " KKT solves. */\n"
    << "#ifndef FLATMPC_CONTROLLER_H\n#define FLATMPC_CONTROLLER_H\n\n"
    << "#include <stdint.h>\n\n"
    << "#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n"
    << "typedef " << (is_float ? "float" : "double") << " fmpc_real;\n"
    << "typedef struct { int32_t region; fmpc_real v[3]; fmpc_real thrust, roll, pitch; } "
       "fmpc_output;\n"
    << "enum { FMPC_OK = 0, FMPC_OUTSIDE = 1, FMPC_INVALID = 2 };\n\n"
    << "#define FMPC_REGIONS " << mpc.regions().size() << "\n"
    << "#define FMPC_STORE_CHECKSUM \"" << checksum << "\"\n\n"
    << "/* x in m, m/s; psi in rad; hint: the previous answer's region or -1.\n"
    << "   FMPC_OK: out holds the region, the first flat input v = (v1, v2, v3)\n"
    << "   (m/s^2) and u = phi_psi(v) clamped into U (thrust m/s^2, roll and pitch\n"
    << "   rad). FMPC_OUTSIDE: no region holds x (out untouched). FMPC_INVALID: a\n"
    << "   non-finite input (out untouched). */\n"
    << "int fmpc_evaluate(const fmpc_real x[6], fmpc_real psi, int32_t hint, fmpc_output *out);\n\n"
    << "#ifdef __cplusplus\n}\n#endif\n\n#endif /* FLATMPC_CONTROLLER_H */\n";
  return h.str();
}

}  // namespace

index::Result<CExport> export_c(const index::ExplicitMpc& mpc, Precision precision,
                                const std::string& store_name, const ExportOptions& options) {
  if (auto ok = exportable(mpc); !ok) return ok.error();
  const index::CondensedMpqp& q = mpc.mpqp();
  const int nz = q.num_decisions(), m = q.num_constraints();
  const int xrows = q.domain.rows();
  auto ld = least_distance(q);
  if (!ld) return ld.error();
  const LeastDistance& t = ld.value();
  const int abytes = (m + 7) / 8, fbytes = (m + xrows + 7) / 8;
  auto records = region_records(mpc, abytes, fbytes);
  if (!records) return records.error();
  Eigen::VectorXd lo, hi;
  q.domain.axis_bounds(&lo, &hi);
  const int cells = kGridCells;
  Eigen::VectorXd scale(index::kStateDim);
  for (int i = 0; i < index::kStateDim; ++i) scale(i) = cells / (hi(i) - lo(i));
  const auto point_query = index::make_locator(index::kDefaultLocator, mpc);
  const std::vector<uint16_t> grid = seed_grid(*point_query, lo, hi, scale, cells);
  WalkExceptions essential, all;
  walk_exceptions(mpc, *point_query, &essential, &all);

  Writer w(precision);
  const bool is_float = precision == Precision::kFloat;
  const Tolerances& tol = is_float ? kFloatTol : kDoubleTol;
  const index::Model& model = mpc.problem().model;
  const std::string checksum_hex = index::checksum_text(mpc.file_info().checksum);
  const char* checksum = checksum_hex.c_str();

  std::ostringstream c;
  c << "/* flatmpc_controller.c: generated by `flatmpc export` from " << store_name << " (checksum "
    << checksum << "); do not edit. */\n"
    << "#include \"flatmpc_controller.h\"\n\n#include <math.h>\n#include <stdint.h>\n\n"
    << "#define FMPC_NZ " << nz << "\n#define FMPC_M " << m << "\n#define FMPC_GRID " << cells
    << "\n#define FMPC_ABYTES " << abytes << "\n#define FMPC_FBYTES " << fbytes
    << "\n#define FMPC_REC (FMPC_ABYTES + FMPC_FBYTES)\n"
    << "#define FMPC_OUTSIDE_MARGIN " << tol.outside << "\n"
    << "#define FMPC_G " << w.real(model.g) << "\n#define FMPC_TMAX " << w.real(model.Tmax)
    << "\n#define FMPC_EPS_MAX " << w.real(model.eps_max) << "\n";
  write_tuning(is_float, tol, c);
  c << "/* Least-distance form of the QP: M u <= w + D x, z = R^-1 u - H^-1 F x. */\n";
  w.reals(c, "fmpc_Mu", t.M);
  w.reals(c, "fmpc_Mnorm", t.mnorm);
  w.reals(c, "fmpc_Mnorm2", t.mnorm2);
  w.reals(c, "fmpc_w", q.w);
  w.reals(c, "fmpc_D", t.D);
  c << "/* W = M M' (the Gram matrix of every pair of rows). */\n";
  w.reals(c, "fmpc_W", t.W);
  c << "/* The first move v = Zu u + Zx x. */\n";
  w.reals(c, "fmpc_Zu", t.Zu);
  w.reals(c, "fmpc_Zx", t.Zx);
  write_box(q.domain, w, c);
  w.reals(c, "fmpc_xlo", lo.transpose());
  w.reals(c, "fmpc_xhi", hi.transpose());
  w.reals(c, "fmpc_grid_scale", scale.transpose());
  const int krows = write_feasible_set(mpc, w, c);
  c << "/* Seed grid: the region at the centre of each cell of X (" << cells << "^6 cells). */\n";
  w.integers(c, "uint16_t", "fmpc_grid", grid);
  c << "/* Regions, by store id: per region the mask of its active rows,\n"
       "   then the mask of its facet rows (ids >= FMPC_M are rows of X). */\n";
  w.integers(c, "uint8_t", "fmpc_regions", records.value());
  c << "/* The regions in the order of their active masks read as numbers. */\n";
  w.integers(c, "uint16_t", "fmpc_by_mask", mask_order(records.value(), abytes, abytes + fbytes));
  {
    std::vector<uint8_t> ctz(256, 0);
    for (int v = 1; v < 256; ++v) {
      while (!((v >> ctz[v]) & 1)) ++ctz[v];
    }
    c << "/* The lowest set bit of each byte. */\n";
    w.integers(c, "uint8_t", "fmpc_ctz8", ctz);
  }
  CExport out;
  write_walk_exceptions(essential, all, options.flash_budget, w, c, &out);
  c << kCRuntime;
  state_bounds(mpc, krows, is_float, &out);
  out.header = header_text(mpc, store_name, checksum, is_float, out.worst_case);
  out.source = c.str();
  out.flash_estimate = w.table_bytes() + kCodeBytes;
  return out;
}

index::Status write_c_export(const CExport& code, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec)
    return index::make_error(index::ErrorCode::kIo, "cannot create " + dir + ": " + ec.message());
  if (auto s = index::write_file_atomically(dir + "/flatmpc_controller.h", code.header); !s)
    return s;
  return index::write_file_atomically(dir + "/flatmpc_controller.c", code.source);
}

}  // namespace flatmpc::codegen
