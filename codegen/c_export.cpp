#include "flatmpc/codegen/c_export.hpp"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>

#include "flatmpc/codegen/worst_case.hpp"
#include "flatmpc/index/atomic_file.hpp"
#include "flatmpc/index/checksum_text.hpp"

#include "c_tables.hpp"

namespace flatmpc::codegen {
namespace {

#include "runtime/parts.inc"

// Tolerances of the generated code, per precision (docs/embedded.md).
struct Tolerances {
  const char* pivot;   // dependency test of the Gram matrix (relative)
  const char* primal;  // violation that makes the QP add a row (scaled)
  const char* hold;    // a region holds x when no facet is violated by more
  // Else the least violated region within this answers (in the library's
  // units: unit rows in x). Double's is the library's, 1e-7; float's is
  // 1e-6 since session 27, as 1e-7 is below float's resolution (x alone is
  // rounded by up to 6e-8 in each coordinate of X's [-1.5, 1.5], and a
  // region's float test by more): with 1e-7 float changed the status of 121
  // of the paper store's facet points and 3 region centres (5 and none with
  // 1e-6, below), most of them called outside for nothing. It was
  // kept at 1e-7 while float could not factor 8 slivers beside regions of
  // very different gains, which a wider loose answer then took (5e-2 off
  // in v): those are stored and tested exactly now.
  const char* loose;
  // Before the QP, a region the walk tried whose violation in the walk's
  // own units (scaled by |M_j|) exceeds this is not tested for the loose
  // answer (in the library's units, a KKT solve and six more): 10^3 to
  // 10^4 times loose, it is far from holding x. After the QP every one is
  // tested (a limit there too changed 109 more facet points' status in
  // float). Float's is 1e-2 since session 28 (1e-3 before): where a walk
  // ends at a facet of the feasible set's boundary that float's rounding
  // calls violated (x within 1e-7 of it), the region it ended in holds x
  // loosely but lay beyond 1e-3 in the walk's units, and the QP and its
  // subset search ran instead (the paper store's region centres: at most 154,983
  // instructions on the board with 1e-2, 368,739 with 1e-3; the same
  // statuses, 50 facet points answered by another region holding them).
  const char* loose_raw;
  const char* tight;  // a row this close to its bound at the QP's optimum may be active
  const char* steer;  // a walk step violated by more than this skips refinement
  int refine;         // steps of iterative refinement of each KKT solve
  // Whether a state the QP proves feasible, whose region the subset search
  // does not find, is answered from the QP's optimum (else outside). Float
  // does not: at the paper store's region centres 36 states take that way,
  // and at 8 of them float's optimum is off by 5e-2 in v (the library's
  // tolerance is 1e-3), so an outside answer, which the vehicle's fallback
  // handles, is the safer one. Double matches the library within 1e-8 there.
  int qp_answers;
  // Beyond a supporting half-space of the feasible set by more than this,
  // x is outside without a QP (well above loose: at a sharp corner a region
  // can hold x loosely although x is beyond such a plane by a little more).
  // Where the QP then finds x infeasible, every row relaxed by this much
  // (in the rows' units) names the candidates (fmpc_within_margin).
  const char* outside;
  // The library's loose tolerance (1e-7): a float state beyond X's box by
  // more is outside (x and the bounds compare exactly), and where K's
  // supporting half-spaces put x beyond the feasible set by more than
  // k_rounding (float's rounding of a unit row's value at x in X), the
  // loose answer takes this instead of loose: a state just beyond the
  // feasible set stays outside, as the library has it (session 27). On the
  // locator test sets, a third of whose states lie within 1e-6 of a facet
  // on either side, float's loose tolerance alone turned 282, 420 and 946
  // such states outside into answers (paper, Np = 2, Np = 1 stores: 6, 4 and
  // 6 with 1e-7); clipped to X exactly, 80, 149 and 145; with K's rows too,
  // 18, 77 and 45, and no state inside the feasible set is lost for it.
  const char* library_loose;
  const char* k_rounding;
  // Float only (session 35): a region held within the loose tolerance
  // answers no state loosely where its gains times its violation exceed
  // this (its law's value that far off the value at its nearest point):
  // the controls' tolerance. The bound is loose where float's violation is
  // its own rounding at a state the region holds: with a quarter of it, 14
  // of scripts/embedded.sh's 42,550 queries changed status (their loose
  // answers 3e-6 to 2.5e-4 off), with 1e-3 one. Double's loose answer is
  // the library's.
  const char* loose_law;
};
constexpr Tolerances kDoubleTol{"1e-12", "1e-10", "0.0",  "1e-7", "1e-3", "1e-7", "1e-2",
                                1,       1,       "1e-5", "1e-7", "1e-9", "0.0"};
constexpr Tolerances kFloatTol{"1e-6f", "1e-5f", "0.0f",  "1e-6f", "1e-2f", "1e-3f", "1e-2f",
                               2,       0,       "1e-5f", "1e-7f", "3e-7f", "1e-3f"};

class Writer {
 public:
  explicit Writer(Precision p) : float_(p == Precision::kFloat) {}
  std::string real(double v) const {
    char buf[40];
    if (float_) {
      // The float nearest v, to 9 digits: they name that float exactly (9
      // digits of v itself can name the float beside it, and a table's
      // low part v - float(v) is then off by a float's spacing).
      std::snprintf(buf, sizeof buf, "%.9gf", static_cast<double>(static_cast<float>(v)));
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
  // Bytes of the tables written so far (and of code written from them).
  std::size_t table_bytes() const { return bytes_; }
  void add_bytes(std::size_t n) { bytes_ += n; }
  // The precision's unit roundoff (2^-24 or 2^-53).
  double roundoff() const { return float_ ? 0x1p-24 : 0x1p-53; }

 private:
  bool float_;
  std::size_t bytes_ = 0;
};

// Flash of the C runtime's code on a Cortex-M4 (Thumb-2, -O2), beside its
// tables: about 13 KiB measured with arm-none-eabi-gcc 12.2 in session 30
// (the QP's written-out scans, counted with the tables, besides); the
// budget counts 16 KiB.
constexpr std::size_t kCodeBytes = 16 * 1024;

// Each row's violation (M_i u - d_i) / |M_i| as C, M's nonzeros (m) and
// the norm as constants.
std::string row_violation(const internal::SparseRows& m, const Eigen::VectorXd& mnorm,
                          const Writer& w, Eigen::Index i) {
  std::ostringstream c;
  c << "(";
  for (int p = m.first[i]; p < m.first[i + 1]; ++p) {
    const double a = m.val[p];
    c << (p == m.first[i] ? (a < 0 ? "-" : "") : (a < 0 ? " - " : " + ")) << w.real(std::abs(a))
      << " * u[" << static_cast<int>(m.col[p]) << "]";
  }
  c << (m.first[i] == m.first[i + 1] ? "0" : "") << " - dv[" << i << "]) / " << w.real(mnorm(i));
  return c.str();
}

// The dual solve's row scan (codegen/runtime/qp.inc) and the rows'
// violations at its optimum (the subset search's tight rows), written out
// row by row (session 30): a loop over M's sparse rows took about 45
// instructions a row, the written-out scan about 13.
void write_qp_scan(const Eigen::MatrixXd& M, const Eigen::VectorXd& mnorm, Writer& w,
                   std::ostringstream& c) {
  // Their flash, counted with the tables: a nonzero's load and multiply-add
  // and its constant, a row's load, divide and compare (the paper's store,
  // 60 rows and 180 nonzeros: 5,580 bytes measured, 5,760 counted).
  const internal::SparseRows m = internal::sparse_rows(M);
  w.add_bytes(2 * (10 * m.col.size() + 18 * static_cast<std::size_t>(M.rows())));
  c << "/* The row most violated beyond *most, each row's violation (M_i u - d_i) / |M_i|,\n"
       "   the first on ties: -1 when none, else its index, its violation in *most. */\n"
       "static int fmpc_qp_scan(const fmpc_real* u, const fmpc_real* dv, fmpc_real* most) {\n"
       "  int j = -1;\n  fmpc_real m = *most, v;\n";
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    c << "  v = " << row_violation(m, mnorm, w, i) << ";\n"
      << "  if (v > m) {\n    m = v;\n    j = " << i << ";\n  }\n";
  }
  c << "  *most = m;\n  return j;\n}\n\n"
    << "/* Every row's violation (M_i u - d_i) / |M_i|, as fmpc_qp_scan computes it. */\n"
       "static void fmpc_qp_violations(const fmpc_real* u, const fmpc_real* dv, fmpc_real* v) {\n";
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    c << "  v[" << i << "] = " << row_violation(m, mnorm, w, i) << ";\n";
  c << "}\n\n";
}

// The low parts of m's entries: float(v - float(v)), so that the float
// literal and its low part hold v to about 48 bits.
template <class Matrix>
Eigen::MatrixXd float_lo_parts(const Matrix& m) {
  return m.unaryExpr(
      [](double v) { return static_cast<double>(static_cast<float>(v - static_cast<float>(v))); });
}

// Row i of M times v, and v -= a M_i', as switches on the row, M's
// nonzeros as constants (session 31: the region test's refinement, its u,
// and the QP's step direction): a loop over the row's nonzeros with their
// look-ups took about 9 instructions a nonzero, a written-out one 3. Each
// sums and rounds as that loop did (in column order, from 0), so every
// result is the same to the bit.
void write_row_kernels(const Eigen::MatrixXd& M, Writer& w, std::ostringstream& c) {
  // Counted with the tables: a nonzero's load, multiply, add, store and
  // constant in each, a row's case and its jump-table entry in each.
  const internal::SparseRows m = internal::sparse_rows(M);
  w.add_bytes(2 * (16 * m.col.size() + 12 * static_cast<std::size_t>(M.rows())));
  c << "/* Row i of M times v, and v -= a M_i' (M's nonzeros as constants). */\n"
       "static fmpc_real fmpc_mrow_dot(int i, const fmpc_real* v) {\n"
       "  const fmpc_real z = 0;\n  switch (i) {\n";
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    c << "  case " << i << ":\n    return z";
    for (int p = m.first[i]; p < m.first[i + 1]; ++p)
      c << " + " << w.real(m.val[p]) << " * v[" << static_cast<int>(m.col[p]) << "]";
    c << ";\n";
  }
  c << "  default:\n    return z;\n  }\n}\n\n"
       "static void fmpc_mrow_sub(int i, fmpc_real a, fmpc_real* v) {\n  switch (i) {\n";
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    c << "  case " << i << ":\n";
    for (int p = m.first[i]; p < m.first[i + 1]; ++p)
      c << "    v[" << static_cast<int>(m.col[p]) << "] -= a * " << w.real(m.val[p]) << ";\n";
    c << "    break;\n";
  }
  c << "  default:\n    break;\n  }\n}\n\n";
}

// X's bounds (a box: a state is clipped into it before it is located, so
// its rows are no region's facets in the C), and the supporting
// half-spaces of the feasible set.
void write_sets(const internal::CTables& t, Writer& w, std::ostringstream& c) {
  c << "/* The parameter set X, a box: xlo <= x <= xhi. */\n";
  w.reals(c, "fmpc_xlo", t.lo.transpose());
  w.reals(c, "fmpc_xhi", t.hi.transpose());
  w.reals(c, "fmpc_grid_scale", t.scale.transpose());
  c << "/* Supporting half-spaces of the feasible set: KH x <= Kh (unit rows). */\n"
    << "#define FMPC_KROWS " << t.Kh.size() << "\n";
  w.reals(c, "fmpc_KH", t.KH);
  w.reals(c, "fmpc_Kh", t.Kh);
}

// The walk's exceptions, as many as the flash budget takes after the tables
// written so far: all of them (no swap search), else the essential ones, or
// as many of them as fit (those of the lowest region ids: a subset still
// sorted), with the swap search (docs/embedded.md). Fills out's counts.
void write_walk_exceptions(const internal::WalkExceptions& essential,
                           const internal::WalkExceptions& all, int regions, std::size_t budget,
                           Writer& w, std::ostringstream& c, CExport* out) {
  const std::size_t base = w.table_bytes() + kCodeBytes;
  const std::size_t room = budget > base ? budget - base : 0;
  internal::ExceptionLayout layout = internal::exception_layout(all.keys, regions);
  const bool swap_search = layout.bytes() > room;
  const internal::WalkExceptions& chosen = swap_search ? essential : all;
  if (swap_search) layout = internal::exception_layout(essential.keys, regions);
  // A prefix of the chosen entries keeps each block's offsets, so the index
  // is the chosen set's; each entry costs 3 bytes more.
  const std::size_t index = layout.bytes() - 3 * chosen.keys.size();
  const std::size_t kept = std::min(room > index ? (room - index) / 3 : 0, chosen.keys.size());
  const std::vector<uint32_t> keys(chosen.keys.begin(), chosen.keys.begin() + kept);
  const std::vector<uint16_t> across(chosen.across.begin(), chosen.across.begin() + kept);
  if (kept < chosen.keys.size()) layout = internal::exception_layout(keys, regions);
  c << "/* The walk's exceptions: facets where the move rule names no region\n"
       "   across, or the wrong one; the region across. Region r's run of them\n"
       "   begins at fmpc_exc_base[r / FMPC_EXC_BLOCK] + fmpc_exc_offset[r]. */\n"
    << "#define FMPC_EXCEPTIONS " << keys.size() << "\n"
    << "#define FMPC_EXC_BLOCK " << layout.block << "\n"
    << "#define FMPC_SWAP_SEARCH " << (swap_search ? 1 : 0) << "\n";
  w.integers(c, "uint32_t", "fmpc_exc_base", layout.base);
  w.integers(c, "uint8_t", "fmpc_exc_offset", layout.offset);
  w.integers(c, "uint8_t", "fmpc_exc_row", layout.row);
  w.integers(c, "uint16_t", "fmpc_exc_across", across);
  out->exceptions = static_cast<int>(keys.size());
  out->exceptions_left_out = static_cast<int>(chosen.keys.size() - keys.size());
  out->swap_search = swap_search;
}

// The precision's maths functions, its tolerances, and the loop limits the
// stated worst case is derived from (worst_case.hpp).
void write_tuning(bool is_float, const Tolerances& tol, std::ostringstream& c) {
  c << "#define FMPC_FLOAT " << (is_float ? 1 : 0) << "\n"
    << (is_float ? "#define FMPC_SQRT sqrtf\n#define FMPC_SIN sinf\n#define FMPC_COS cosf\n"
                   "#define FMPC_ASIN asinf\n#define FMPC_ATAN atanf\n#define FMPC_FMA fmaf\n"
                 : "#define FMPC_SQRT sqrt\n#define FMPC_SIN sin\n#define FMPC_COS cos\n"
                   "#define FMPC_ASIN asin\n#define FMPC_ATAN atan\n#define FMPC_FMA fma\n")
    << "#define FMPC_PIVOT_TOL " << tol.pivot << "\n#define FMPC_PRIMAL_TOL " << tol.primal
    << "\n#define FMPC_HOLD_TOL " << tol.hold << "\n#define FMPC_LOOSE_TOL " << tol.loose
    << "\n#define FMPC_TIGHT_TOL " << tol.tight << "\n#define FMPC_STEER_TOL " << tol.steer
    << "\n#define FMPC_REFINE " << tol.refine << "\n#define FMPC_QP_ANSWERS " << tol.qp_answers
    << "\n#define FMPC_LIB_TOL " << tol.library_loose << "\n#define FMPC_K_ROUNDING "
    << tol.k_rounding << "\n#define FMPC_LOOSE_RAW " << tol.loose_raw << "\n#define FMPC_LOOSE_LAW "
    << tol.loose_law << "\n#define FMPC_QP_WARM 1\n"
    << "#define FMPC_MAX_WALK " << kMaxWalk << "\n#define FMPC_MAX_QP_ITER " << kMaxQpIterations
    << "\n#define FMPC_MAX_TIGHT " << kMaxTight << "\n#define FMPC_MAX_FLIPS " << kMaxFlips
    << "\n#define FMPC_MAX_DETOURS " << kMaxDetours << "\n#define FMPC_NEAREST " << kNearest
    << "\n#define FMPC_STORED_PER_FIND " << kStoredBoxesPerFind
    << "\n#define FMPC_MAX_SUBSET_TESTS " << kMaxSubsetTests << "\n#define FMPC_MAX_DETOUR_TESTS "
    << kMaxDetourTests << "\n\n";
}

// The worst case over every state (worst_case.hpp) and the stack of the
// deepest call chain: fmpc_kkt and fmpc_rhs of the runtime, five KKT
// states live at once (evaluate, locate and the QP's optimum it keeps, the
// subset search or the walk, a test), the nearest regions with their KKT
// points (session 31), and the walk's record of the states it saw (9 bytes
// a step) or the QP relaxed by K's margin: its right-hand sides, its KKT
// state and the QP's own factor and vectors.
void state_bounds(const internal::CTables& t, bool is_float, long long max_instructions,
                  CExport* out) {
  const int nz = t.nz, m = t.m;
  // The runtime counts the allowance in 32 bits.
  const long long most = std::numeric_limits<std::int32_t>::max();
  out->worst_case = worst_case(m, nz, t.facet_rows, static_cast<int>(t.Kh.size()), out->swap_search,
                               {}, max_instructions > 0 ? std::min(max_instructions, most) : most,
                               static_cast<int>(out->stored_regions.size()));
  out->step_costs = step_limits(nz, static_cast<int>(t.Kh.size()), out->swap_search);
  const std::size_t real = is_float ? sizeof(float) : sizeof(double);
  // fmpc_kkt: with the mask and count of the facets its scan found violated
  // since session 36.
  const std::size_t kkt = 12 + nz + t.abytes + (nz * nz + 2 * nz) * real;
  const std::size_t rhs = sizeof(void*) + m * (real + 1);
  const std::size_t nearest = 4 + static_cast<std::size_t>(kNearest) * (kkt + 4 + real);
  const std::size_t qp = nz + (nz * nz + 5 * nz) * real;
  const std::size_t seen = static_cast<std::size_t>(kMaxWalk) * (2 * sizeof(std::int32_t) + 1);
  // The QP relaxed by K's margin (fmpc_within_margin) keeps its right-hand
  // sides and a KKT state beside locate's, under its solve.
  const std::size_t within_margin = rhs + kkt + qp;
  out->ram_estimate = 5 * kkt + rhs + nearest + std::max({seen, within_margin}) + 1024;
}

// What the searches pay for each step from a query's allowance (the bound's
// per-step costs, named as step_limits names them; runtime/kkt.inc's
// fmpc_spend) and what every query pays outside it. The allowance itself,
// FMPC_MAX_INSTRUCTIONS, is the stated bound, in the header.
void write_allowance(const CExport& out, std::ostringstream& c) {
  const StepCosts costs;
  c << "/* What each step costs in a query's allowance (FMPC_MAX_INSTRUCTIONS, the\n"
       "   stated bound, in the header), in instructions as the bound counts them. */\n"
    << "#define FMPC_COST_ALWAYS " << always_paid(costs) << "\n"
    << "#define FMPC_COST_HALF_SPACE " << costs.half_space << "\n";
  for (const StepLimit& s : out.step_costs) {
    std::string name = s.name;
    for (char& ch : name) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    c << "#define FMPC_COST_" << name << " " << s.instructions << "\n";
  }
  // A region test's cost by the region's active rows (fmpc_cost_test), and
  // a steering test's before it refines (fmpc_cost_steer).
  for (const char* kind : {"test", "steer"}) {
    const std::string prefix = std::string(kind) + "_rows_";
    c << "static const int32_t fmpc_cost_" << kind << "_rows[FMPC_NZ + 1] = {";
    for (const StepLimit& s : out.step_costs) {
      if (s.name.rfind(prefix, 0) == 0) c << s.instructions << ", ";
    }
    c << "};\n";
  }
  c << "\n";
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
    << " * const. Needs <math.h> (sqrt, sin, cos, asin, atan" << (is_float ? ", fma" : "")
    << ") and <stdint.h>.\n"
    << " * Compile it without -ffast-math: its tolerances and two-float sums rely\n"
    << " * on IEEE rounding.\n"
    << " * Worst case over every state, by construction (each step paid from a\n"
    << " * query's allowance at its cost, STM32F405 -O2 float; docs/embedded.md):\n"
    << " * at most " << worst.instructions << " instructions (the loop limits allow "
    << worst.by_limits << "), " << worst.depth << " walk steps,\n * " << worst.kkt_solves
    << " KKT solves. A query the allowance cannot pay for is FMPC_OUTSIDE."
    << (is_float ? ""
                 : "\n * These counts are the float build's: this double build is not timed\n"
                   " * (where double is emulated in software, as on the Cortex-M4, each\n"
                   " * step takes many times the instructions counted).")
    << " */\n"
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
    << "   rad). FMPC_OUTSIDE: no region found holding x: x outside the feasible\n"
    << "   set, or the search's limits or its allowance reached first (out\n"
    << "   untouched). FMPC_INVALID: a non-finite input (out untouched). */\n"
    << "int fmpc_evaluate(const fmpc_real x[6], fmpc_real psi, int32_t hint, fmpc_output *out);\n\n"
    << "/* The stated bound: no query is counted more instructions (the comment\n"
    << "   above says how they are counted). */\n"
    << "#define FMPC_MAX_INSTRUCTIONS " << worst.instructions << "\n"
    << "/* What a query was counted, and whether it ran out of its allowance (then\n"
    << "   FMPC_OUTSIDE says only that no region was found within it, not that x\n"
    << "   is outside the feasible set; spent is then the whole allowance). */\n"
    << "typedef struct { int32_t spent; int32_t out_of_allowance; } fmpc_spending;\n"
    << "/* fmpc_evaluate with an allowance of its own, max_instructions (at most\n"
    << "   FMPC_MAX_INSTRUCTIONS: a query that would need more is answered\n"
    << "   FMPC_OUTSIDE once it is spent), reporting what the query was counted\n"
    << "   into *spending (when not null). fmpc_evaluate is this with\n"
    << "   FMPC_MAX_INSTRUCTIONS and no report. */\n"
    << "int fmpc_evaluate_within(const fmpc_real x[6], fmpc_real psi, int32_t hint,\n"
    << "                         int32_t max_instructions, fmpc_output *out,\n"
    << "                         fmpc_spending *spending);\n\n"
    << "#ifdef __cplusplus\n}\n#endif\n\n#endif /* FLATMPC_CONTROLLER_H */\n";
  return h.str();
}

// The tables of point location: the seed grid, the start beside x, the
// regions' records and their order, the region with no active row.
void write_location(const internal::CTables& t, Writer& w, std::ostringstream& c) {
  c << "/* Seed grid: the region at the centre of each cell of X (" << internal::kGridCells
    << "^6 cells). */\n";
  w.integers(c, "uint16_t", "fmpc_grid", t.grid);
  c << "/* The walk's start beside x: a k-d tree over the regions' centres, their\n"
       "   coordinates quantized to 16 bits of X's sides (node k's children 2k and\n"
       "   2k + 1; node k's axis in the nibble k % 2 of fmpc_near_dim[k / 2]; the\n"
       "   nodes from FMPC_NEAR_LEAVES on are leaves), per leaf a region; per\n"
       "   region its centre's coordinates to 4 bits (two a\n"
       "   byte, coordinate d in the nibble d % 2 of byte 3 r + d / 2); and a\n"
       "   bit per cell of a grid over X, set where a centre lies in the cell. */\n"
    << "#define FMPC_NEAR_DEPTH " << t.near.depth << "\n#define FMPC_NEAR_LEAVES " << t.near.leaves
    << "u\n#define FMPC_NEAR_OCCUPANCY " << internal::kNearOccupancy << "u\n#define FMPC_NEAR_DIST "
    << internal::kNearDistance << "\n";
  w.reals(c, "fmpc_near_scale", t.near.scale.transpose());
  w.integers(c, "uint16_t", "fmpc_near_cut", t.near.cut);
  // Two nodes' axes a byte (node k's in the low nibble when k is even):
  // 8 KiB of flash, which the regions float cannot factor take instead.
  std::vector<uint8_t> dims((t.near.dim.size() + 1) / 2, 0);
  for (std::size_t k = 0; k < t.near.dim.size(); ++k)
    dims[k / 2] |= static_cast<uint8_t>(t.near.dim[k] << (4 * (k % 2)));
  w.integers(c, "uint8_t", "fmpc_near_dim", dims);
  w.integers(c, "uint16_t", "fmpc_near_leaf", t.near.leaf);
  w.integers(c, "uint8_t", "fmpc_near_point", t.near.point);
  w.integers(c, "uint8_t", "fmpc_near_occupied", t.near.occupied);
  c << "/* Regions, by store id: per region the mask of its active rows,\n"
       "   then the mask of its facet rows among the constraint rows (X's rows\n"
       "   are never violated at a state clipped into X). */\n";
  w.integers(c, "uint8_t", "fmpc_regions", t.records);
  c << "/* The regions in the order of their active masks read as numbers. */\n";
  w.integers(c, "uint16_t", "fmpc_by_mask", t.by_mask);
  c << "/* The lowest set bit of each byte. */\n";
  w.integers(c, "uint8_t", "fmpc_ctz8", t.ctz8);
  c << "/* The region with no active row (-1: none), its facet values a x + b\n"
       "   (the walk's units) and their rows. */\n"
    << "#define FMPC_HUB " << t.hub.region << "\n#define FMPC_HUB_ROWS " << t.hub.row.size()
    << "\n/* Where the largest a x + b lies within this of 0, the rows are computed\n"
       "   again as the KKT test computes them (64 roundings of the largest term). */\n"
    << "#define FMPC_HUB_BAND " << w.real(64.0 * t.hub.scale * 2.0 * w.roundoff()) << "\n";
  w.integers(c, "uint8_t", "fmpc_hub_row", t.hub.row);
  w.reals(c, "fmpc_hub_a", t.hub.a);
  w.reals(c, "fmpc_hub_b", t.hub.b);
}

// The regions float cannot factor, their rows and first move's law centred
// at their centres (c_tables.hpp's StoredRegions); none in double.
void write_stored(const internal::StoredRegions& st, Writer& w, std::ostringstream& c) {
  c << "/* Regions whose active set float cannot factor: per region (ids\n"
       "   ascending) its centre c, v(c), the first move's gains F (v = v(c) +\n"
       "   F (x - c)) and their lo parts, and its facets' unit rows a and values\n"
       "   b at c, each with its lo part (the region is b + a (x - c) <= 0),\n"
       "   entries fmpc_st_first[s] .. fmpc_st_first[s + 1]; its box (the lower\n"
       "   corner, then the upper, widened by float's rounding); fmpc_st_all, the\n"
       "   box of those boxes (most states lie outside it and skip them). */\n"
    << "#define FMPC_STORED " << st.id.size() << "\n";
  if (st.id.empty()) return;
  c << "#define FMPC_STORED_K " << st.fewest_active << "\n#define FMPC_ST_LAW " << st.law.cols()
    << "\n";
  w.integers(c, "uint16_t", "fmpc_st_id", st.id);
  w.integers(c, "uint16_t", "fmpc_st_first", st.first);
  w.reals(c, "fmpc_st_c", st.centre);
  w.reals(c, "fmpc_st_box", st.box);
  Eigen::MatrixXd all(1, st.box.cols());
  const Eigen::Index half = st.box.cols() / 2;
  all.leftCols(half) = st.box.leftCols(half).colwise().minCoeff();
  all.rightCols(half) = st.box.rightCols(half).colwise().maxCoeff();
  w.reals(c, "fmpc_st_all", all);
  w.reals(c, "fmpc_st_v", st.law);
  w.integers(c, "uint8_t", "fmpc_st_row", st.row);
  w.reals(c, "fmpc_st_a", st.a);
  w.reals(c, "fmpc_st_al", st.a_lo);
  w.reals(c, "fmpc_st_b", st.b);
  w.reals(c, "fmpc_st_bl", st.b_lo);
}

}  // namespace

index::Result<CExport> export_c(const index::ExplicitMpc& mpc, Precision precision,
                                const std::string& store_name, const ExportOptions& options) {
  if (options.max_instructions != 0 && options.max_instructions < always_paid())
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "max_instructions " + std::to_string(options.max_instructions) +
                                 " is below the " + std::to_string(always_paid()) +
                                 " instructions every query pays (the start beside x and the "
                                 "answer)");
  auto analysed = internal::analyse_store(mpc);
  if (!analysed) return analysed.error();
  const internal::CTables& t = analysed.value();
  const index::CondensedMpqp& q = mpc.mpqp();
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
    << "#define FMPC_NZ " << t.nz << "\n#define FMPC_M " << t.m << "\n#define FMPC_GRID "
    << internal::kGridCells << "\n#define FMPC_ABYTES " << t.abytes << "\n#define FMPC_FBYTES "
    << t.fbytes << "\n#define FMPC_REC (FMPC_ABYTES + FMPC_FBYTES)\n"
    << "#define FMPC_OUTSIDE_MARGIN " << tol.outside << "\n"
    << "#define FMPC_G " << w.real(model.g) << "\n#define FMPC_TMAX " << w.real(model.Tmax)
    << "\n#define FMPC_EPS_MAX " << w.real(model.eps_max) << "\n";
  write_tuning(is_float, tol, c);
  c << "/* Least-distance form of the QP: M u <= w + D x, z = R^-1 u - H^-1 F x. */\n";
  w.reals(c, "fmpc_Mnorm", t.qp.mnorm);
  w.reals(c, "fmpc_Mnorm2", t.qp.mnorm2);
  write_qp_scan(t.qp.M, t.qp.mnorm, w, c);
  write_row_kernels(t.qp.M, w, c);
  w.reals(c, "fmpc_w", q.w);
  w.reals(c, "fmpc_D", t.qp.D);
  if (is_float) {
    // The largest |w_j| + sum_c |D_jc| |x_c| over X: what float's own d_j
    // rounds by, in units of its roundoff (regions.inc's fmpc_slack).
    const Eigen::VectorXd xmax = t.lo.cwiseAbs().cwiseMax(t.hi.cwiseAbs());
    const Eigen::VectorXd dscale = q.w.cwiseAbs() + t.qp.D.cwiseAbs() * xmax;
    c << "/* w's and D's low parts: w + w_lo and D + D_lo to about 48 bits; per\n"
         "   row the largest |w_j| + |D_j| |x| over X. */\n";
    w.reals(c, "fmpc_w_lo", float_lo_parts(q.w));
    w.reals(c, "fmpc_D_lo", float_lo_parts(t.qp.D));
    w.reals(c, "fmpc_dscale", dscale);
  }
  c << "/* W = M M' (the Gram matrix of every pair of rows). */\n";
  w.reals(c, "fmpc_W", t.qp.W);
  c << "/* The first move v = Zu u + Zx x. */\n";
  w.reals(c, "fmpc_Zu", t.qp.Zu);
  w.reals(c, "fmpc_Zx", t.qp.Zx);
  if (is_float) {
    c << "/* Zu M': the first move's gain of each row's multiplier (the loose\n"
         "   answer's gains, fmpc_scaled_violation). */\n";
    w.reals(c, "fmpc_ZuM", t.qp.Zu * t.qp.M.transpose());
  }
  write_sets(t, w, c);
  write_location(t, w, c);
  CExport out;
  const internal::StoredRegions stored =
      is_float ? internal::float_unfactorable(mpc, t.qp, std::strtod(tol.pivot, nullptr), t.centres)
               : internal::StoredRegions{};
  write_stored(stored, w, c);
  out.stored_regions.assign(stored.id.begin(), stored.id.end());
  write_walk_exceptions(t.essential, t.all, mpc.num_regions(), options.flash_budget, w, c, &out);
  state_bounds(t, is_float, options.max_instructions, &out);
  write_allowance(out, c);
  for (const char* part : kCRuntimeParts) c << part;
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
