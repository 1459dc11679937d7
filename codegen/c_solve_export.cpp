#include "flatmpc/codegen/c_solve_export.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "flatmpc/index/checksum_text.hpp"

namespace flatmpc::codegen {
namespace {

// A number as C source, exact in double (17 digits), rounded once in float.
std::string num(double v, Precision p) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  std::string s = buf;
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return p == Precision::kFloat ? s + "f" : s;
}

// "{a, b, ..., c}" of a row a th <= b as C: the coefficients, then b.
template <class Row>
std::string row_c(const Row& a, double b, Precision p) {
  std::string s = "{";
  for (Eigen::Index i = 0; i < a.size(); ++i) s += num(a(i), p) + ", ";
  return s + num(b, p) + "}";
}

const char* kRuntime = R"C(
/* Row r as a th - b (> 0: violated). */
static fmpc_real fmpc_row(const fmpc_real *r, const fmpc_real *th) {
  fmpc_real s = -r[FMPC_NTHETA];
  int i;
  for (i = 0; i < FMPC_NTHETA; ++i) s += r[i] * th[i];
  return s;
}

/* The largest violation of region k at th, and (row) where. */
static fmpc_real fmpc_violation(int32_t k, const fmpc_real *th, int32_t *row) {
  fmpc_real worst = -1e30f;
  int32_t i;
  *row = -1;
  for (i = fmpc_first[k]; i < fmpc_first[k + 1]; ++i) {
    const fmpc_real v = fmpc_row(fmpc_rows[i], th);
    if (v > worst) {
      worst = v;
      *row = i;
    }
  }
  return worst;
}

int fmpc_solve(const fmpc_real theta[FMPC_NTHETA], fmpc_real out[FMPC_NOUT]) {
  fmpc_real tol = FMPC_TOL, least;
  int32_t at = FMPC_SEED, from = -1, best = -1, row, next, k;
  int i, j, step;
  for (i = 0; i < FMPC_NTHETA; ++i) {
    if (!isfinite(theta[i])) return FMPC_INVALID;
    if (FMPC_TOL_SCALES && fabs(theta[i]) > 1) {
      const fmpc_real t = FMPC_TOL * (fmpc_real)fabs(theta[i]);
      if (t > tol) tol = t;
    }
  }
  for (i = 0; i < FMPC_NDOMAIN; ++i) {
    if (fmpc_row(fmpc_domain[i], theta) > tol) return FMPC_OUTSIDE;
  }
  /* The walk: across the most violated facet to the region named there. */
  for (step = 0; step < FMPC_MAX_WALK; ++step) {
    if (fmpc_violation(at, theta, &row) <= 0) {
      best = at;
      break;
    }
    next = row >= 0 ? fmpc_across[row] : -1;
    if (next < 0 || next == from) break;
    from = at;
    at = next;
  }
  /* Else every region: the first holding theta, or the least violated
     within the tolerance. */
  if (best < 0) {
    least = tol;
    for (k = 0; k < FMPC_NREGIONS; ++k) {
      const fmpc_real v = fmpc_violation(k, theta, &row);
      if (v <= 0) {
        best = k;
        break;
      }
      if (v <= least) {
        least = v;
        best = k;
      }
    }
    if (best < 0) return FMPC_OUTSIDE;
  }
  for (j = 0; j < FMPC_NOUT; ++j) {
    const fmpc_real *l = fmpc_law[best][j];
    fmpc_real s = l[FMPC_NTHETA];
    for (i = 0; i < FMPC_NTHETA; ++i) s += l[i] * theta[i];
    out[j] = s;
  }
  return FMPC_OK;
}
)C";

// The tables of the C source: the domain's rows, and per region where its
// rows start, its rows, the region across each and its law.
void write_tables(const index::ExplicitSolution& s, Precision precision, long long total_rows,
                  std::ostringstream& c) {
  const index::Polytope& domain = s.mpqp().domain;
  const int n = s.num_regions(), k = s.num_outputs();
  c << "static const fmpc_real fmpc_domain[" << std::max<Eigen::Index>(domain.rows(), 1)
    << "][FMPC_NTHETA + 1] = {\n";
  for (Eigen::Index i = 0; i < domain.rows(); ++i)
    c << "  " << row_c(domain.H.row(i), domain.h(i), precision) << ",\n";
  if (domain.rows() == 0) c << "  {0}\n";
  c << "};\n";
  c << "static const int32_t fmpc_first[FMPC_NREGIONS + 1] = {";
  long long at = 0;
  for (int r = 0; r <= n; ++r) {
    c << (r % 16 == 0 ? "\n  " : " ") << at << (r < n ? "," : "");
    if (r < n) at += s.region(r).H.rows();
  }
  c << "\n};\n";
  c << "static const fmpc_real fmpc_rows[" << std::max(total_rows, 1LL)
    << "][FMPC_NTHETA + 1] = {\n";
  for (const auto& r : s.regions()) {
    for (Eigen::Index i = 0; i < r.H.rows(); ++i)
      c << "  " << row_c(r.H.row(i), r.h(i), precision) << ",\n";
  }
  c << "};\n";
  c << "static const int32_t fmpc_across[" << std::max(total_rows, 1LL) << "] = {";
  long long i = 0;
  for (const auto& r : s.regions()) {
    for (int across : r.facet_neighbor) c << (i++ % 16 == 0 ? "\n  " : " ") << across << ",";
  }
  c << "\n};\n";
  c << "static const fmpc_real fmpc_law[FMPC_NREGIONS][FMPC_NOUT][FMPC_NTHETA + 1] = {\n";
  for (const auto& r : s.regions()) {
    c << "  {";
    for (int j = 0; j < k; ++j) c << (j ? ", " : "") << row_c(r.F.row(j), r.mu(j), precision);
    c << "},\n";
  }
  c << "};\n";
}

}  // namespace

index::Result<CExport> export_solution_c(const index::ExplicitSolution& s, Precision precision,
                                         const std::string& store_name) {
  const int p = s.num_parameters(), k = s.num_outputs(), n = s.num_regions();
  long long total_rows = 0;
  Eigen::Index widest = 0;
  for (const auto& r : s.regions()) {
    total_rows += r.H.rows();
    widest = std::max(widest, r.H.rows());
  }
  if (total_rows > 0x7fffffffLL || n < 1)
    return index::make_error(index::ErrorCode::kUnsupported,
                             "the store is too large for the export's 32-bit tables");
  // Walks start where ExplicitSolution's do: at the region of the box centre.
  Eigen::VectorXd lo, hi;
  const index::Polytope& domain = s.mpqp().domain;
  domain.axis_bounds(&lo, &hi);
  const int seed = std::max(0, s.locate_rtree(index::ParamVector(0.5 * (lo + hi))));
  const bool single = precision == Precision::kFloat;
  const char* real = single ? "float" : "double";

  CExport out;
  out.worst_case.depth = kMaxSolveWalk + n;
  out.worst_case.kkt_solves = 0;
  out.worst_case.half_spaces =
      domain.rows() + static_cast<long long>(kMaxSolveWalk) * widest + total_rows;
  // Instructions on a Cortex-M4F (an estimate, not measured on the board for
  // these kinds): a row's p multiply-adds and loop, 4 p + 12 each.
  out.worst_case.instructions = out.worst_case.half_spaces * (4LL * p + 12) + 40LL * k * (p + 1);

  const std::string checksum = index::checksum_text(s.file_info().checksum);
  std::ostringstream h;
  h << "/* flatmpc_controller.h: generated by `flatmpc export` from " << store_name << " (checksum "
    << checksum << ").\n"
    << "   Problem: kind " << index::to_string(s.problem().kind) << " \"" << s.problem().name
    << "\", " << p << " parameters, " << k << " outputs, " << n << " regions; precision " << real
    << ".\n"
    << "   int fmpc_solve(theta, out): FMPC_OK and out = z*(theta) (its first FMPC_NOUT\n"
    << "   entries), FMPC_OUTSIDE (no region holds theta), FMPC_INVALID (a non-finite\n"
    << "   entry); out is untouched unless FMPC_OK. C99, tables static const, no heap, reentrant.\n"
    << "   Worst case over every parameter, by construction: at most " << out.worst_case.half_spaces
    << " half-spaces of\n"
    << "   FMPC_NTHETA + 1 terms (a walk of at most " << kMaxSolveWalk
    << " regions, then every region),\n"
    << "   about " << out.worst_case.instructions << " instructions on a Cortex-M4F. */\n"
    << "#ifndef FLATMPC_CONTROLLER_H\n#define FLATMPC_CONTROLLER_H\n\n#include <stdint.h>\n\n"
    << "typedef " << real << " fmpc_real;\n"
    << "#define FMPC_NTHETA " << p << "\n#define FMPC_NOUT " << k << "\n"
    << "enum { FMPC_OK = 0, FMPC_OUTSIDE = 1, FMPC_INVALID = 2 };\n\n"
    << "int fmpc_solve(const fmpc_real theta[FMPC_NTHETA], fmpc_real out[FMPC_NOUT]);\n\n"
    << "#endif\n";
  out.header = h.str();

  std::ostringstream c;
  c << "/* flatmpc_controller.c: generated by `flatmpc export` from " << store_name << " (checksum "
    << checksum << "). */\n"
    << "#include <math.h>\n\n#include \"flatmpc_controller.h\"\n\n"
    << "#define FMPC_NREGIONS " << n << "\n#define FMPC_NDOMAIN " << domain.rows() << "\n"
    << "#define FMPC_MAX_WALK " << kMaxSolveWalk << "\n#define FMPC_SEED " << seed
    << "\n"
    // The library's boundary tolerance in double; in float one relative to
    // the parameter's size (float's rounding of a row's terms).
    << "#define FMPC_TOL " << (single ? "1e-5f" : "1e-7") << "\n"
    << "#define FMPC_TOL_SCALES " << (single ? 1 : 0) << "\n\n";
  write_tables(s, precision, total_rows, c);
  c << kRuntime;
  out.source = c.str();
  const std::size_t bytes = single ? 4 : 8;
  out.flash_estimate = bytes * static_cast<std::size_t>(p + 1) *
                           static_cast<std::size_t>(total_rows + domain.rows() + n * k) +
                       4 * static_cast<std::size_t>(total_rows + n + 1) + 2048;
  out.ram_estimate = 256 + bytes * static_cast<std::size_t>(p);
  return out;
}

}  // namespace flatmpc::codegen
