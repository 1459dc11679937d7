// Internal to the C exporter: the analysis of a store, every table the
// generated controller needs as numbers (c_tables.cpp). c_export.cpp only
// formats them as C; nothing here knows the C's syntax.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/region_points.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::codegen::internal {

// Cells per axis of the seed grid: 4^6 = 4,096 cells (8 KiB of flash; 5^6,
// 31 KiB, until session 28, when the start beside x took more of the
// flash: the walks and counts of the workload are as with 5^6).
constexpr int kGridCells = 4;

// The QP in least-distance form (as index::DenseQpSolver): H = R'R,
// z = R^-1 u - H^-1 F x, and G z <= w + S x  <=>  M u <= w + D x with
// M = G R^-1, D = S + G H^-1 F; W = M M'; the first move v = Zu u + Zx x.
struct LeastDistance {
  Eigen::MatrixXd M, D, W, Zu, Zx;
  Eigen::VectorXd mnorm, mnorm2;  // |M_i| and |M_i|^2 (1 for a zero row)
};

// A matrix by its nonzeros, row by row: row i is val[p] at column col[p]
// for p in [first[i], first[i + 1]), columns ascending. The C's rows of M
// are written out from it (the QP's scans since session 30, its row
// products since session 31; a table of it from session 22): where the
// problem decouples M is mostly zeros (the quadcopter's axes meet only in
// S_v: 180 of its 540 entries are not zero). Only exact zeros are left out,
// so each product's sum is the dense one's, to the bit. Columns fit a byte and nonzeros 16 bits
// because exportable() allows at most 255 rows and 255 decisions (65,025 entries).
struct SparseRows {
  std::vector<uint16_t> first{0};
  std::vector<uint8_t> col;
  std::vector<double> val;
};
SparseRows sparse_rows(const Eigen::MatrixXd& m);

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

// The exceptions as the C stores them (3 bytes each, session 21): per
// region its entries in a run, the row (1 byte) and the region across (2
// bytes), found by a scan of the region's few; where a region's run begins
// is a 4-byte base per block of `block` regions plus a 1-byte offset per
// region (the largest block, at most 16, whose offsets fit in a byte).
// `regions` regions; keys sorted (region, then row), as WalkExceptions.
struct ExceptionLayout {
  int block = 1;
  std::vector<uint32_t> base;   // per block, then the total: (regions + block - 1) / block + 1
  std::vector<uint8_t> offset;  // per region and one more: its first entry minus its block's base
  std::vector<uint8_t> row;     // per entry
  std::size_t bytes() const;    // with the regions across (2 bytes an entry)
};
ExceptionLayout exception_layout(const std::vector<uint32_t>& keys, int regions);

// The walk's start beside x (docs/embedded.md, issue 26): a k-d tree in
// heap order over the regions' Chebyshev centres, coordinates quantized to 16 bits
// of X's sides, each leaf keeping one of its at most kNearLeafPoints
// centres (the medoid), and per region its centre's coordinates to 4 bits
// (session 28; per leaf to 8 bits before), so that a start farther than
// kNearDistance is refused; and an occupancy bitmap of
// kNearOccupancy^6 cells, set where a centre lies, which spares the descent
// elsewhere. About the unconstrained region, every centre lies far (0.3 of
// X's sides at the median), and a walk from one took 8 regions where the
// seed grid's took 2. As the library's seed tree (index/seed_tree.hpp),
// with one point a leaf, not eight (flash). Leaves of 1 centre (session
// 28, when the centres to 4 bits and the facet masks without X's rows
// freed the flash; of 2 from session 21, of 4 before): 32,768 leaves for
// the paper's store, 204 KiB of tables. With 2 centres a leaf the region
// centres' walks took 12 steps at p99 and 24 at most; with 1, 7 and 17.
// Since session 34 the tree is not complete: in heap order, its leaves are
// a tenth more than its centres (22,137 for the paper's store, not 32,768,
// 12,643 of them empty; 162 KiB of tables, 209 before), the spare ones for
// the runs of equal coordinates a cut cannot part. With none spare, or a
// quarter, or a half, 3, 1 and 1 facet points of scripts/embedded.sh's
// workload were called outside, two of the three out of allowance (1 with
// the complete tree, 0 with a tenth).
constexpr int kNearLeafPoints = 1;
constexpr int kNearSpareLeaves = 10;  // in percent of the leaves the centres need
constexpr int kNearOccupancy = 6;     // cells a side: 46,656 bits
constexpr int kNearDistance = 26;     // in 1/256 of X's sides: 0.1
struct NearTree {
  int depth = 0;   // the deepest leaf's
  int leaves = 0;  // heap order: nodes 1 .. leaves - 1 cut, leaves .. 2 leaves - 1 are leaves
  Eigen::VectorXd scale;          // 65535 / X's sides
  std::vector<uint16_t> cut;      // node 1 .. leaves - 1 ([0] unused)
  std::vector<uint8_t> dim;       // the axis node k cuts
  std::vector<uint16_t> leaf;     // the region per leaf (node leaves + i); 0xFFFF: none
  std::vector<uint8_t> point;     // per region its centre's coordinates >> 12, two a byte (3 each)
  std::vector<uint8_t> occupied;  // a bit per occupancy cell
};
// The quantized coordinates of x, as the runtime computes them.
std::array<uint16_t, 6> near_quantize(const NearTree& t, const Eigen::VectorXd& lo,
                                      const Eigen::Ref<const Eigen::VectorXd>& x);
// Coordinate d of region's centre as the runtime compares it: in 1/256 of
// X's sides, the middle of its 4-bit bin.
int near_coordinate(const NearTree& t, int region, int d);
// The region the runtime's descent gives at x (-1: none), for the tests.
int near_seed(const NearTree& t, const Eigen::VectorXd& lo,
              const Eigen::Ref<const Eigen::VectorXd>& x);

// The region with no active row (the unconstrained law, where most of X's
// volume lies: the uniform states' and the closed-loop trajectories' usual
// answer), whose KKT point is u = 0: its facet values are affine in x, so
// the runtime tests it with its rows written out (session 21): row f's value
// a_f x + b_f in the walk's units, row[f] its row id; the rows of X are left
// out (the search's x is clipped into X, where they hold). region -1: none.
// a x + b rounds otherwise than the KKT test's (0 - (w_j + D_j x)) / |M_j|,
// so at a state on a facet one could give 0 and the other 1e-13 (session
// 22: 31 states on faces of X of the Np = 1 store, answered by another
// region): where the largest value lies within `scale` times the
// precision's rounding band of 0, the runtime computes the rows again the
// KKT test's way. scale: the largest |b_f| + sum_i |a_fi| max|x_i| over X.
struct HubRows {
  int region = -1;
  std::vector<uint8_t> row;
  Eigen::MatrixXd a;  // rows x 6
  Eigen::VectorXd b;
  double scale = 0.0;
};

// The regions whose active set float cannot factor (session 26): the
// runtime's Cholesky of their Gram matrix, from W rounded to float, meets a
// pivot below FMPC_PIVOT_TOL (emulated here in float, in the runtime's
// order, with a margin: kStoredPivotMargin times the tolerance). On the
// paper's store 8 regions of nine active rows, their Gram matrices'
// condition 2.6e11; the next least pivot is 243 times the tolerance. No
// factorization in float answers them well (docs/embedded-history.md,
// session 25), so the float export stores their rows and their first
// move's law, centred at their centres, and tests and answers them from
// those: b_f + a_f (x - c) <= 0 for each facet f (the library's unit rows,
// b_f their value at c), v = v(c) + F (x - c). They are slivers (Chebyshev
// radius 4.7e-7, 0.9 long, gains of 1.1e5 across), so x - c is formed
// exactly (two floats) and a_f, b_f and F are stored as two floats each
// (hi, then lo = the rest), the sums taken in about twice float's
// precision: a state 3e-8 from a facet is told on its side, and v is as
// the library's anywhere in the region.
constexpr double kStoredPivotMargin = 10.0;
struct StoredRegions {
  std::vector<uint16_t> id;     // ascending
  std::vector<uint16_t> first;  // per region its first facet entry, then the total
  int fewest_active = 0;        // the fewest active rows of a stored region
  Eigen::MatrixXd centre;       // per region its centre c (rounded to float), 6 a row
  Eigen::MatrixXd box;          // per region its bounding box: lower corner, upper (12)
  Eigen::MatrixXd law;          // per region v(c) (3), F row by row (3 x 6), then F's lo parts
  std::vector<uint8_t> row;     // per facet entry its candidate row id
  Eigen::MatrixXd a, a_lo;      // per facet entry its unit row, 6, as two floats
  Eigen::VectorXd b, b_lo;      // per facet entry a c - h, as two floats
};
// The regions of the store float cannot factor, stored as above.
StoredRegions float_unfactorable(const index::ExplicitMpc& mpc, const LeastDistance& qp,
                                 double pivot_tol,
                                 const std::vector<index::InteriorPoint>& centres);

// Every table of the controller, for one store.
struct CTables {
  int nz = 0, m = 0, xrows = 0;  // decisions, constraint rows, rows of X
  int abytes = 0, fbytes = 0;    // bytes of a region's active and facet masks
  LeastDistance qp;
  Eigen::VectorXd lo, hi, scale;  // X's bounds; the seed grid's cells per unit
  // Supporting half-spaces of the feasible set: KH x <= Kh, unit rows.
  Eigen::MatrixXd KH;
  Eigen::VectorXd Kh;
  std::vector<uint16_t> grid;  // the seed grid's region per cell
  NearTree near;
  std::vector<uint8_t> records;   // per region: active mask, facet mask
  std::vector<uint16_t> by_mask;  // region ids in the order of their active masks
  std::vector<uint8_t> ctz8;      // the lowest set bit of each byte
  WalkExceptions essential, all;
  HubRows hub;
  std::vector<index::InteriorPoint> centres;  // the regions' Chebyshev centres
  int facet_rows = 0;                         // the most constraint facet rows of one region
};

// Fails when the store does not fit the tables' types (more than 255 rows
// or decisions, more than 65,535 regions), X is not a box, or H is not
// positive definite.
index::Result<CTables> analyse_store(const index::ExplicitMpc& mpc);

}  // namespace flatmpc::codegen::internal
