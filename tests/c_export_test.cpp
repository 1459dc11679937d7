// The exported C controller against the library (its oracle): both
// precisions are compiled with the host's C compiler under
// -std=c99 -pedantic -Wall -Wextra -Werror and run on the locator test set
// (uniform, near facets, trajectories with hints) plus non-finite inputs.
//   double: the same status as the sequential search; the same region, or
//           (on a shared facet) one that holds x with the same law;
//           v, thrust, roll, pitch within 1e-9.
//   float:  at most 0.2 % of states change status; v, thrust, roll, pitch
//           within 1e-3.
// Stores: the paper's (Np = 3), Np = 2 and Np = 1 (35 regions, fewer than
// 4 bytes of active mask: the runtime's other way of comparing masks).
#include "flatmpc/codegen/c_export.hpp"
#include "flatmpc/codegen/worst_case.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <random>
#include <sstream>

#include "c_driver.hpp"
#include "c_tables.hpp"
#include "flatmpc/index/flatness.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/region_points.hpp"
#include "kkt_oracle.hpp"
#include "state_samples.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

constexpr const char* kDriver = R"C(
#include <stdio.h>
#include "flatmpc_controller.h"
/* One query per line: x1..x6 psi hint; one answer per line:
   status region v1 v2 v3 thrust roll pitch. With TEST_ALLOWANCE defined
   (driver_within), fmpc_evaluate_within with that allowance, each answer
   followed by what the query was counted and whether it ran out. With
   TEST_LONGEST_PATHS (a controller built with FMPC_LONGEST_PATHS and its
   step marks calling fmpc_mark), each answer followed by what
   fmpc_longest_paths returned for its region (-1: not run) and the steps
   it marked, a bit each. */
#ifdef TEST_LONGEST_PATHS
int fmpc_longest_paths(int32_t r, const fmpc_real x[6], fmpc_real psi);
void fmpc_mark(int step, int phase);
static unsigned long marked;
void fmpc_mark(int step, int phase) {
  (void)phase;
  marked |= 1ul << step;
}
#endif
int main(int argc, char **argv) {
  FILE *in = fopen(argv[1], "r"), *out = fopen(argv[2], "w");
  double q[8];
  if (argc < 3 || !in || !out) return 2;
  while (fscanf(in, "%lf %lf %lf %lf %lf %lf %lf %lf", &q[0], &q[1], &q[2], &q[3], &q[4], &q[5],
                &q[6], &q[7]) == 8) {
    fmpc_real x[6];
    fmpc_output o = {-7, {0, 0, 0}, 0, 0, 0};
    int i, status;
#ifdef TEST_LONGEST_PATHS
    int how;
#endif
#ifdef TEST_ALLOWANCE
    fmpc_spending spent = {-7, -7};
#endif
    for (i = 0; i < 6; ++i) x[i] = (fmpc_real)q[i];
#ifdef TEST_ALLOWANCE
    status = fmpc_evaluate_within(x, (fmpc_real)q[6], (int32_t)q[7], TEST_ALLOWANCE, &o, &spent);
#else
    status = fmpc_evaluate(x, (fmpc_real)q[6], (int32_t)q[7], &o);
#endif
    fprintf(out, "%d %ld %.17g %.17g %.17g %.17g %.17g %.17g", status, (long)o.region,
            (double)o.v[0], (double)o.v[1], (double)o.v[2], (double)o.thrust, (double)o.roll,
            (double)o.pitch);
#ifdef TEST_ALLOWANCE
    fprintf(out, " %ld %ld", (long)spent.spent, (long)spent.out_of_allowance);
#endif
#ifdef TEST_LONGEST_PATHS
    marked = 0;
    how = status == 0 ? fmpc_longest_paths(o.region, x, (fmpc_real)q[6]) : -1;
    fprintf(out, " %d %lu", how, marked);
#endif
    fprintf(out, "\n");
  }
  fclose(in);
  fclose(out);
  return 0;
}
)C";

std::string driver_within(long long allowance) {
  return "#define TEST_ALLOWANCE " + std::to_string(allowance) + "\n" + kDriver;
}

const Eigen::IOFormat kFull(Eigen::FullPrecision, 0, ",", ",");

struct Query {
  index::StateVector x;
  double psi = 0.0;
  int hint = -1;
};

struct Answer {
  int status = -1;
  long region = -7;
  double v[3] = {0, 0, 0};
  double thrust = 0, roll = 0, pitch = 0;
  long spent = -1, out_of_allowance = -1;  // driver_within's report
};

class CExport : public ::testing::TestWithParam<int> {
 protected:
  // The store of the paper's problem with horizon GetParam(), loaded once.
  static const index::ExplicitMpc& store(int horizon) {
    static std::map<int, std::unique_ptr<index::ExplicitMpc>> loaded;
    auto& p = loaded[horizon];
    if (!p) {
      auto mpc = index::ExplicitMpc::load(testing::store_with_horizon(horizon));
      EXPECT_TRUE(mpc) << mpc.error().message;
      if (mpc) p = std::make_unique<index::ExplicitMpc>(std::move(mpc).value());
    }
    return *p;
  }
  const index::ExplicitMpc& mpc() const { return store(GetParam()); }

  // Exports, compiles and runs the controller on the queries with the
  // driver (C source); edit and header_edit (optional) change the C source
  // and header first.
  std::vector<Answer> run(codegen::Precision precision, const std::vector<Query>& queries,
                          const std::string& tag, const codegen::ExportOptions& options = {},
                          const std::function<void(std::string*)>& edit = {},
                          const std::string& driver = kDriver,
                          const std::function<void(std::string*)>& header_edit = {}) const {
    namespace fs = std::filesystem;
    const std::string dir =
        testing::temp_path("c_export_" + tag + "_np" + std::to_string(GetParam()));
    fs::create_directories(dir);
    auto code = codegen::export_c(mpc(), precision, "test store", options);
    EXPECT_TRUE(code) << code.error().message;
    if (!code) return {};
    if (edit) edit(&code.value().source);
    if (header_edit) header_edit(&code.value().header);
    EXPECT_TRUE(codegen::write_c_export(code.value(), dir));
    {
      std::ofstream q(dir + "/queries.txt");
      q.precision(17);
      for (const Query& e : queries) {
        for (int i = 0; i < 6; ++i) q << e.x(i) << ' ';
        q << e.psi << ' ' << e.hint << '\n';
      }
    }
    std::vector<Answer> out;
    for (const std::string& line : testing::run_c_driver(dir, driver.c_str(), "-O2")) {
      // Reads back "nan"/"inf" too (for the untouched outputs).
      std::istringstream ls(line);
      Answer r;
      std::string f[10];
      for (auto& s : f) ls >> s;
      r.status = std::atoi(f[0].c_str());
      r.region = std::atol(f[1].c_str());
      for (int i = 0; i < 3; ++i) r.v[i] = std::strtod(f[2 + i].c_str(), nullptr);
      r.thrust = std::strtod(f[5].c_str(), nullptr);
      r.roll = std::strtod(f[6].c_str(), nullptr);
      r.pitch = std::strtod(f[7].c_str(), nullptr);
      if (!f[9].empty()) {
        r.spent = std::atol(f[8].c_str());
        r.out_of_allowance = std::atol(f[9].c_str());
      }
      out.push_back(r);
    }
    fs::remove_all(dir);
    return out;
  }

  std::vector<Query> workload() const {
    std::vector<Query> q;
    std::mt19937_64 rng(17);
    std::uniform_real_distribution<double> yaw(-3.1, 3.1);
    for (const testing::Sample& s : testing::samples(mpc(), 6000, 6000, 60, 50)) {
      q.push_back({s.x, yaw(rng), s.hint});
    }
    return q;
  }

  // One interior point of every region (its Chebyshev centre), no hint:
  // the states near the corners of X that uniform samples hardly visit.
  std::vector<Query> every_region() const {
    std::vector<Query> q;
    for (const index::InteriorPoint& c : index::region_centres(mpc())) q.push_back({c.x, 0.3, -1});
    return q;
  }

  // every_region(), then a point just inside a facet of each region (as
  // scripts/embedded.sh's facet class).
  std::vector<Query> every_region_and_a_facet_point() const {
    std::vector<Query> q = every_region();
    const std::vector<index::InteriorPoint> centres = index::region_centres(mpc());
    for (std::size_t id = 0; id < centres.size(); ++id) {
      const auto f = index::facet_points(mpc(), static_cast<int>(id), centres[id].x);
      if (!f.empty()) q.push_back({f[id % f.size()], 0.3, -1});
    }
    return q;
  }

  // States along the normal of a boundary facet of each region (the facet
  // its centre's ray along the normal leaves through, with no region
  // across), at each signed distance of beyond (positive: outside), rounded
  // to float; *side (optional) gets each state's distance.
  std::vector<Query> along_boundary_facets(const std::vector<double>& beyond,
                                           std::vector<double>* side = nullptr) const {
    const std::vector<index::InteriorPoint> centres = index::region_centres(mpc());
    std::vector<Query> q;
    for (int r = 0; r < mpc().num_regions(); ++r) {
      const index::InteriorPoint& c = centres[static_cast<std::size_t>(r)];
      if (!(c.radius > 1e-4)) continue;  // the ray's exit is not a corner's
      const index::Region reg = mpc().region(r);
      for (Eigen::Index f = 0; f < reg.H.rows(); ++f) {
        if (reg.facet_neighbor[static_cast<std::size_t>(f)] >= 0) continue;
        const index::StateVector d = reg.H.row(f).transpose();
        double t = 0.0;
        if (index::first_row_hit(reg.H * d, reg.h - reg.H * c.x, &t) != f) continue;
        for (const double s : beyond) {
          q.push_back({index::rounded_to_float(index::StateVector(c.x + (t + s) * d)),
                       index::rounded_to_float(0.3), -1});
          if (side) side->push_back(s);
        }
        break;
      }
    }
    return q;
  }
};

// a and b give the same answers, bit for bit (status, and where answered
// the region and every output).
void expect_same_answers(const std::vector<Answer>& a, const std::vector<Answer>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].status, b[i].status) << "query " << i;
    if (a[i].status != 0) continue;
    ASSERT_EQ(a[i].region, b[i].region) << "query " << i;
    for (int k = 0; k < 3; ++k) ASSERT_EQ(a[i].v[k], b[i].v[k]) << "query " << i;
    ASSERT_EQ(a[i].thrust, b[i].thrust) << "query " << i;
    ASSERT_EQ(a[i].roll, b[i].roll) << "query " << i;
    ASSERT_EQ(a[i].pitch, b[i].pitch) << "query " << i;
  }
}

// The largest difference in v, thrust, roll and pitch. Near the apex
// v = (0, 0, -g) the thrust vanishes and the angles of phi_psi swing by
// tenths of a radian for a change of 1e-6 in v (they do not matter there:
// the angles tilt a thrust of nothing), so they count only where the thrust
// exceeds kApexThrust.
constexpr double kApexThrust = 1e-2;
// In float the attitude counts where the thrust exceeds 0.5 m/s^2 (SPEC
// section 9).
constexpr double kFloatApexThrust = 0.5;
double control_error(const index::Control& c, const Answer& a, double apex = kApexThrust) {
  double e = std::abs(c.u.thrust - a.thrust);
  if (c.u.thrust > apex) {
    e = std::max(e, std::abs(c.u.roll - a.roll));
    e = std::max(e, std::abs(c.u.pitch - a.pitch));
  }
  for (int i = 0; i < 3; ++i) e = std::max(e, std::abs(c.v(i) - a.v[i]));
  return e;
}

// The law of region r at the query, from its KKT system solved in long
// double (the oracle where the library's affine law loses digits).
index::Control kkt_control(const index::ExplicitMpc& mpc, int r, const Query& q) {
  const auto sol = testing::exact_plan(mpc.mpqp(), mpc.regions()[r].active, q.x);
  index::Control c;
  for (int i = 0; i < 3; ++i) c.v(i) = static_cast<double>(sol(i));
  c.u = index::applied_input(c.v, q.psi, mpc.problem().model);
  return c;
}

// The largest difference between an answer and region's law at the query.
double control_error(const index::ExplicitMpc& mpc, const Query& q, int region, const Answer& a) {
  index::Control c;
  mpc.control_in(region, q.x, q.psi, &c);
  return control_error(c, a);
}

// Where the library's affine law is itself off by more than 1e-9 (it is
// formed once per region; large multipliers cancel in it, which the
// extended-precision plan of active_set_law.cpp now keeps to round-off), the C answer,
// solved at the point, must be within 1e-9 of the region's KKT point solved
// in long double instead.
// max_relaxed: the most answers (a fraction) that may match the long-double
// KKT point rather than the library's law.
void expect_library_answers(const index::ExplicitMpc& mpc, const std::vector<Query>& q,
                            const std::vector<Answer>& a, double max_relaxed = 0.01) {
  ASSERT_EQ(a.size(), q.size());
  int inside = 0, other_region = 0, by_kkt = 0;
  for (size_t i = 0; i < q.size(); ++i) {
    const int expected = mpc.locate_first_hit(q[i].x);
    ASSERT_EQ(a[i].status, expected >= 0 ? 0 : 1)
        << "query " << i << ": region " << expected << ", x = " << q[i].x.transpose().format(kFull);
    if (expected < 0) continue;
    ++inside;
    if (a[i].region != expected) {
      // Only on a shared facet: the region named holds x too, with the same law.
      ++other_region;
      ASSERT_GE(a[i].region, 0);
      ASSERT_LT(a[i].region, static_cast<long>(mpc.regions().size()));
      ASSERT_LE(mpc.regions()[a[i].region].violation(q[i].x), index::kBoundaryTolerance)
          << "query " << i;
    }
    if (control_error(mpc, q[i], expected, a[i]) <= 1e-9) continue;
    ++by_kkt;
    const int r = static_cast<int>(a[i].region);
    ASSERT_LE(control_error(kkt_control(mpc, r, q[i]), a[i]), 1e-9)
        << "query " << i << ", region " << r << ", x = " << q[i].x.transpose().format(kFull)
        << ", psi = " << q[i].psi << "; the library's law is off by "
        << control_error(mpc, q[i], r, a[i]);
  }
  EXPECT_GT(inside, static_cast<int>(q.size()) / 2);
  EXPECT_LE(other_region, static_cast<int>(q.size()) / 1000);
  EXPECT_LE(by_kkt, max_relaxed * static_cast<double>(q.size()));
  std::printf("double: %d of %zu answers match the long-double KKT point, not the library's law\n",
              by_kkt, q.size());
}

TEST_P(CExport, DoubleGivesTheLibrarysAnswers) {
  const std::vector<Query> q = workload();
  expect_library_answers(mpc(), q, run(codegen::Precision::kDouble, q, "double"));
}

// The walk's exception table only shortens walks: with a flash budget too
// small for it (the swap search on, every failed walk left to the QP), the
// answers are the same, given the allowance the longer searches take (on
// the paper's store one state takes 550,830 as counted, above the default
// 500,000 of session 35: a flight build without the table states a bound
// it sets with --max-instructions).
TEST_P(CExport, WithoutTheWalksExceptionsTheAnswersAreTheSame) {
  codegen::ExportOptions tight;
  tight.flash_budget = 16 * 1024;
  tight.max_instructions = 2 * codegen::kMaxInstructions;
  auto code = codegen::export_c(mpc(), codegen::Precision::kDouble, "s", tight);
  ASSERT_TRUE(code);
  EXPECT_EQ(code.value().exceptions, 0);
  EXPECT_GT(code.value().exceptions_left_out, 0);
  EXPECT_TRUE(code.value().swap_search);
  EXPECT_NE(code.value().source.find("#define FMPC_SWAP_SEARCH 1"), std::string::npos);
  auto roomy = codegen::export_c(mpc(), codegen::Precision::kDouble, "s");
  ASSERT_TRUE(roomy);
  EXPECT_GT(roomy.value().exceptions, 0);
  EXPECT_LE(roomy.value().flash_estimate, codegen::ExportOptions{}.flash_budget);
  const std::vector<Query> q = workload();
  expect_library_answers(mpc(), q, run(codegen::Precision::kDouble, q, "tight", tight));
}

// Double at one interior point of every region, not a sample (issue 26).
// The library's law was off by more than 1e-9 in 542 of the paper store's
// 20,125 regions (small ones with large multipliers) until it solved those
// plans in extended precision (issue 28): now none is, and at most 1 in
// 2,000 answers may be held to the long-double KKT point instead.
TEST_P(CExport, DoubleGivesTheLibrarysAnswersAtEveryRegion) {
  const std::vector<Query> q = every_region();
  expect_library_answers(mpc(), q, run(codegen::Precision::kDouble, q, "double_every"), 5e-4);
}

// Where the QP proves x feasible but the subset search after it does not
// find the region (its flip limit left the kept set out), x is answered
// from the QP's optimum, which is the law's value at x, not called outside.
// With no flips allowed the search tries the QP's own set only, so the
// regions the builder kept another degenerate set for take that path: at
// every region's interior point, every feasible state is answered, with
// the library's controls.
// A source edit for run(): the generated line `from` becomes `to`.
std::function<void(std::string*)> edit_defines(
    std::vector<std::pair<std::string, std::string>> changes) {
  return [changes](std::string* c) {
    for (const auto& [from, to] : changes) {
      const std::size_t at = c->find(from + "\n");
      ASSERT_NE(at, std::string::npos) << from;
      c->replace(at, from.size(), to);
    }
  };
}

// Sets the value of a #define of the C, whatever it was.
void set_define(std::string* c, const std::string& name, const std::string& value) {
  const std::string define = "#define " + name + " ";
  const std::size_t at = c->find(define);
  ASSERT_NE(at, std::string::npos) << name;
  const std::size_t end = c->find('\n', at);
  c->replace(at + define.size(), end - at - define.size(), value);
}

// A source edit for run(): the C's text `from`, found exactly once,
// becomes `to` (a rule of the search turned off, to compare with).
std::function<void(std::string*)> replace_once(std::string from, std::string to) {
  return [from, to](std::string* c) {
    const std::size_t at = c->find(from);
    ASSERT_NE(at, std::string::npos) << from;
    ASSERT_EQ(c->find(from, at + 1), std::string::npos) << from;
    c->replace(at, from.size(), to);
  };
}

// How many queries `with` counted less than `without`; none may count
// more (a rule that only ever saves instructions).
int counted_less(const std::vector<Answer>& with, const std::vector<Answer>& without) {
  int fewer = 0;
  EXPECT_EQ(with.size(), without.size());
  for (std::size_t i = 0; i < with.size() && i < without.size(); ++i) {
    EXPECT_LE(with[i].spent, without[i].spent) << "query " << i;
    fewer += with[i].spent < without[i].spent;
  }
  return fewer;
}

// The controller's fmpc_evaluate set aside (kept, unused) for one whose
// body is body (C, with x, psi, hint and out in scope).
void answer_instead(std::string* c, const std::string& body) {
  const std::string entry =
      "int fmpc_evaluate(const fmpc_real x[6], fmpc_real psi, int32_t hint, fmpc_output* out) {";
  const std::size_t at = c->find(entry);
  ASSERT_NE(at, std::string::npos);
  c->replace(at, entry.size(),
             "static int fmpc_evaluate_unused(const fmpc_real x[6], fmpc_real psi, int32_t hint,\n"
             "                                fmpc_output* out) {");
  *c += "\n" + entry + "\n  (void)fmpc_evaluate_unused;\n  (void)psi;\n  (void)hint;\n" + body +
        "  return 0;\n}\n";
}

// The walk's start beside x (fmpc_near_seed), answered in place of the
// controller's answer, at every region's centre: the runtime's descent
// gives the region the exporter's tables give (codegen::internal::near_seed,
// in double: the same arithmetic), in double at every centre and in float
// but where x's quantized coordinates round the other way; most centres
// start there, a third or more from their own region.
void answer_the_start_beside_x(std::string* c) {
  answer_instead(c, "  out->region = fmpc_near_seed(x);\n");
}

// The refined test of the region a query's hint names, answered in place
// of the controller's answer: its reading (the largest scaled facet
// violation, fmpc_test_region) in v[0].
void answer_the_test_of_the_hint(std::string* c) {
  answer_instead(
      c,
      "  fmpc_rhs d;\n  fmpc_kkt s;\n  uint8_t facet[8 * FMPC_FBYTES];\n"
      "  int worst, refine = 0, nf = 0;\n  fmpc_rhs_at(&d, x);\n"
      "  out->region = hint;\n"
      "  out->v[0] = fmpc_test_region(hint, x, &d, &s, &worst, 0, &refine, facet, &nf);\n");
}

// Float's refined test reads a region as double's does (session 35): at
// every region's centre and a point just inside a facet of each, rounded
// to float for both, where double's reading of the region itself (the
// largest scaled facet violation) lies within 1e-2 of 0, where it decides,
// float's is within 2e-2 of it, and within 1e-3 at all but 1 % of them.
// Float formed d(x) = w + D x in its own sums until then: w_j and D_j x
// cancel where constraints are active, and amplified by an
// ill-conditioned set's multipliers the reading was off by up to 0.99
// (against double's at the unrounded points: of the paper store's 20,148
// such readings, 124 off by more than 1e-2 and 905 by more than 1e-3).
// With d exact where the refinement and the slacks near 0 read it, none
// and 42, the worst 9.5e-3 (here, 86 of 20,030). The hub (no KKT solve)
// and the regions float cannot factor (stored, read in the library's
// units) are left out.
TEST_P(CExport, FloatsRefinedTestReadsARegionAsDoubleDoes) {
  std::vector<Query> q = every_region_and_a_facet_point();
  const int regions = mpc().num_regions();
  for (std::size_t i = 0; i < q.size(); ++i) {
    q[i].x = q[i].x.cast<float>().cast<double>();
    q[i].hint = static_cast<int>(i % static_cast<std::size_t>(regions));
  }
  auto code = codegen::export_c(mpc(), codegen::Precision::kFloat, "s");
  ASSERT_TRUE(code);
  const std::vector<int>& stored = code.value().stored_regions;
  const std::vector<Answer> f =
      run(codegen::Precision::kFloat, q, "test_float", {}, answer_the_test_of_the_hint);
  const std::vector<Answer> d =
      run(codegen::Precision::kDouble, q, "test_double", {}, answer_the_test_of_the_hint);
  ASSERT_EQ(f.size(), q.size());
  ASSERT_EQ(d.size(), q.size());
  int compared = 0, over_1e3 = 0;
  double worst = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    const int r = q[i].hint;
    // Where double's reading lies within 1e-2 of 0, where the readings
    // decide; beyond, only their size differs (the slacks far from 0 are
    // read from the Gram table in float).
    if (mpc().region(r).active.empty() ||
        std::find(stored.begin(), stored.end(), r) != stored.end() ||
        !(std::abs(d[i].v[0]) <= 1e-2))
      continue;
    ++compared;
    const double e = std::abs(f[i].v[0] - d[i].v[0]);
    over_1e3 += e > 1e-3;
    worst = std::max(worst, e);
    EXPECT_LE(e, 2e-2) << "region " << r
                       << (i < static_cast<std::size_t>(regions) ? " centre" : " facet point")
                       << ": float " << f[i].v[0] << ", double " << d[i].v[0];
  }
  std::printf(
      "float's refined test against double's: %d readings, %d off by more than 1e-3, "
      "the worst by %.3g\n",
      compared, over_1e3, worst);
  EXPECT_GE(compared, static_cast<int>(q.size()) / 4);
  EXPECT_LE(over_1e3, compared / 100);
}

TEST_P(CExport, TheRuntimesStartBesideXIsTheExportersAtEveryRegion) {
  const auto tables = codegen::internal::analyse_store(mpc());
  ASSERT_TRUE(tables) << tables.error().message;
  const codegen::internal::NearTree& tree = tables.value().near;
  const std::vector<Query> q = every_region();
  for (const codegen::Precision precision :
       {codegen::Precision::kDouble, codegen::Precision::kFloat}) {
    const bool is_float = precision == codegen::Precision::kFloat;
    const std::vector<Answer> a =
        run(precision, q, is_float ? "near_float" : "near_double", {}, answer_the_start_beside_x);
    ASSERT_EQ(a.size(), q.size());
    int differ = 0, started = 0, own = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      const long got = a[i].region;
      const int expected = codegen::internal::near_seed(tree, tables.value().lo, q[i].x);
      differ += got != expected;
      if (got < 0) continue;
      ASSERT_LT(got, mpc().num_regions());
      ++started;
      own += got == static_cast<long>(i);
    }
    // Measured with leaves of 2 centres (session 21; leaves of 4 before):
    // in float 657 of the paper store's 20,125 differ (88 of Np = 2's
    // 1,523; 566 and 58 before), x's quantized coordinates rounding the
    // other way at a cut or at the distance's limit: twice the leaves put
    // cuts between centres closer together; in double 19,540 centres start
    // beside x (the rest from the seed grid: the leaf's centre lies beyond
    // 0.1), 16,014 from their own region (1,354 and 1,019 of 1,523; 18,261
    // and 8,182 of 20,125 before). Session 34's tree in heap order, a
    // tenth of its leaves spare, each cut on the axis that parts its rank:
    // in double 20,106 of the paper store's centres start beside x, 20,105
    // from their own region (20,030 and 19,972 with the complete tree,
    // whose cuts took the widest axis); in float 19,684 (19,294). Since
    // session 36 both precisions quantize x in float, as the exporter
    // quantizes the centres, and none differs: 20,105 start beside x, 20,104
    // from their own region, in either precision.
    std::printf(
        "%s: %d of %zu starts differ from the exporter's, %d start beside x, %d in "
        "their own region\n",
        is_float ? "float" : "double", differ, q.size(), started, own);
    EXPECT_EQ(differ, 0);
    EXPECT_GE(started, static_cast<int>(q.size()) * 4 / 5);
    EXPECT_GE(own, static_cast<int>(q.size()) * 3 / 5);
    if (GetParam() == 3 && !is_float) {
      EXPECT_GE(own, static_cast<int>(q.size()) * 99 / 100);
    }
  }
  // A leaf for each centre and a tenth more, in heap order: the nodes
  // before the leaves cut, the leaves name distinct regions.
  EXPECT_EQ(tree.cut.size(), static_cast<std::size_t>(tree.leaves));
  EXPECT_EQ(tree.leaf.size(), static_cast<std::size_t>(tree.leaves));
  EXPECT_LE(tree.leaves, mpc().num_regions() * (100 + codegen::internal::kNearSpareLeaves) / 100);
  EXPECT_LE(tree.depth > 0 ? 1LL << (tree.depth - 1) : 1LL, tree.leaves);
  EXPECT_GE(1LL << tree.depth, tree.leaves);
  std::vector<int> named;
  for (const uint16_t r : tree.leaf) {
    if (r != 0xFFFF) named.push_back(r);
  }
  std::sort(named.begin(), named.end());
  EXPECT_EQ(std::adjacent_find(named.begin(), named.end()), named.end());
}

// The region with no active row is tested from its rows written out (a
// x + b: u = 0 there), not by a KKT solve: in double both ways give the same
// answers at the locator test set (uniform states, many in that region or
// starting their walk there, states within 1e-6 of facets, trajectories).
TEST_P(CExport, TheHubsRowsAnswerAsItsKktTest) {
  const auto tables = codegen::internal::analyse_store(mpc());
  ASSERT_TRUE(tables) << tables.error().message;
  const int hub = tables.value().hub.region;
  ASSERT_GE(hub, 0);
  EXPECT_TRUE(mpc().region(hub).active.empty());
  const std::vector<Query> q = workload();
  const std::string define = "#define FMPC_HUB " + std::to_string(hub);
  const std::vector<Answer> rows = run(codegen::Precision::kDouble, q, "hub_rows");
  const std::vector<Answer> kkt = run(codegen::Precision::kDouble, q, "hub_kkt", {},
                                      edit_defines({{define, "#define FMPC_HUB -1"}}));
  ASSERT_EQ(rows.size(), q.size());
  ASSERT_EQ(kkt.size(), q.size());
  int at_hub = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    ASSERT_EQ(rows[i].status, kkt[i].status) << "query " << i;
    ASSERT_EQ(rows[i].region, kkt[i].region) << "query " << i;
    at_hub += rows[i].region == hub;
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(rows[i].v[k], kkt[i].v[k], 1e-12) << "query " << i;
  }
  // Measured: 8,240 of the paper store's 15,000 states answer from that
  // region (8,375 of Np = 2's).
  std::printf("%d of %zu states answered by the region with no active row\n", at_hub, q.size());
  EXPECT_GT(at_hub, static_cast<int>(q.size()) / 10);
}

// The QP's iteration limit and the limits on the KKT tests of the subset
// search and of a detour, and a query's allowance (worst_case.hpp), are
// what make the stated bound tight; they
// must leave room where the search finds the region. At every region's
// centre, in float (which tests the most: 55 subset sets at the paper
// store's hardest state), every answer is the same, bit for bit, with each
// limit and the allowance halved and with all of them lifted.
TEST_P(CExport, TheLimitsAndTheAllowanceHaveTwiceTheRoomAtEveryRegionsCentre) {
  const std::vector<Query> q = every_region();
  const auto limits = [](int numerator, int denominator) {
    std::vector<std::pair<std::string, std::string>> changes;
    for (const auto& [name, value] : {std::pair{"FMPC_MAX_QP_ITER", codegen::kMaxQpIterations},
                                      {"FMPC_MAX_SUBSET_TESTS", codegen::kMaxSubsetTests},
                                      {"FMPC_MAX_DETOUR_TESTS", codegen::kMaxDetourTests}}) {
      const std::string define = std::string("#define ") + name + " ";
      changes.emplace_back(define + std::to_string(value),
                           define + std::to_string(value * numerator / denominator));
    }
    return edit_defines(changes);
  };
  codegen::ExportOptions half;
  half.max_instructions = codegen::kMaxInstructions / 2;
  const auto lift_allowance = [](std::string* h) {
    set_define(h, "FMPC_MAX_INSTRUCTIONS", "2000000000");
  };
  const std::vector<Answer> halved =
      run(codegen::Precision::kFloat, q, "halved", half, limits(1, 2));
  const std::vector<Answer> lifted =
      run(codegen::Precision::kFloat, q, "lifted", {}, limits(1 << 16, 1), kDriver, lift_allowance);
  ASSERT_EQ(halved.size(), q.size());
  expect_same_answers(halved, lifted);
}

// A walk with no detour left stops at a region it has tested before
// (fmpc_walk, session 32): every region after it would be one it has tested
// already. So the rule changes no answer and only ever saves instructions:
// at every region's centre and a point just inside a facet of each, in
// float, the answers are bit for bit those of the walk without the rule,
// no query is counted more, and on the paper's store some are counted less.
TEST_P(CExport, AWalkWithNoDetourLeftStopsAtARegionItHasTested) {
  const std::vector<Query> q = every_region_and_a_facet_point();
  const auto without_rule =
      replace_once("||\n                                  detours == FMPC_MAX_DETOURS)", "|| 0)");
  const std::string driver = driver_within(codegen::kMaxInstructions);
  const std::vector<Answer> with = run(codegen::Precision::kFloat, q, "seen_stop", {}, {}, driver);
  const std::vector<Answer> without =
      run(codegen::Precision::kFloat, q, "seen_go_on", {}, without_rule, driver);
  ASSERT_EQ(with.size(), q.size());
  expect_same_answers(with, without);
  const int fewer = counted_less(with, without);
  std::printf("a region seen before with no detour left: %d of %zu queries counted less\n", fewer,
              q.size());
  if (GetParam() == 3) {
    EXPECT_GT(fewer, 0);
  }
}

// Where the QP proves x infeasible (by round-off, at a boundary facet), the
// first of the sets it ended on that holds x exactly answers (session 33),
// not the loose answer after all were tested. At every region's centre and
// a point just inside a facet of each, in both precisions, the answers are
// bit for bit those of the offers without the stop, and no query is counted
// more; on the paper's store some float queries are counted less.
TEST_P(CExport, TheInfeasibleQpsOffersStopAtARegionHoldingX) {
  const std::vector<Query> q = every_region_and_a_facet_point();
  const auto without_stop =
      replace_once("if (v <= FMPC_HOLD_TOL) { /* exactly: no loose answer needed */", "if (0) {");
  const std::string driver = driver_within(codegen::kMaxInstructions);
  for (const auto precision : {codegen::Precision::kFloat, codegen::Precision::kDouble}) {
    const std::vector<Answer> with = run(precision, q, "offers_stop", {}, {}, driver);
    const std::vector<Answer> without = run(precision, q, "offers_go_on", {}, without_stop, driver);
    ASSERT_EQ(with.size(), q.size());
    ASSERT_EQ(without.size(), q.size());
    // Where a set offered holds x by the test and the search without the
    // stop ends elsewhere (another region holding x on their shared facet
    // within the precision's rounding, or, in float, no loose answer whose
    // law is within FMPC_LOOSE_LAW), the stop answers the set, as the
    // library answers the first region holding x exactly: an answer may
    // differ there only, and only to the library's region (session 35's
    // float test, d exact: 2 of the paper store's 40,250 queries).
    // Elsewhere bit for bit the same.
    std::vector<Answer> same = without;
    int moved = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      if (with[i].status != 0 || (without[i].status == 0 && with[i].region == without[i].region))
        continue;
      const index::StateVector x =
          precision == codegen::Precision::kFloat ? index::rounded_to_float(q[i].x) : q[i].x;
      EXPECT_EQ(with[i].region, mpc().locate_first_hit(x)) << "query " << i;
      same[i] = with[i];
      ++moved;
    }
    EXPECT_LE(moved, static_cast<int>(q.size()) / 10000);
    expect_same_answers(with, same);
    const int fewer = counted_less(with, without);
    const bool is_float = precision == codegen::Precision::kFloat;
    std::printf("the infeasible QP's offers, %s: %d of %zu queries counted less\n",
                is_float ? "float" : "double", fewer, q.size());
    if (GetParam() == 3 && is_float) {
      EXPECT_GT(fewer, 0);
    }
  }
}

// The QP started from the least violated region the walk tried ends where
// the cold start ends: at every region's centre, in double, the same status
// and the same controls whether it starts warm or cold. The subset search is
// turned off so that the QP's own optimum answers wherever the walk fails.
TEST_P(CExport, TheWarmStartedQpAnswersAsTheColdOne) {
  const std::vector<Query> q = every_region();
  const auto with = [](const char* warm) {
    return edit_defines({{"#define FMPC_MAX_FLIPS 3", "#define FMPC_MAX_FLIPS 0"},
                         {"#define FMPC_QP_WARM 1", warm}});
  };
  // Without flips the searches after the QP run longer than the default
  // allowance was set for (a cold start's at one centre of the paper's
  // store took more than it in session 31): the loop limits alone bound
  // these runs, so that only the start differs.
  codegen::ExportOptions limits;
  limits.max_instructions = 0;
  const std::vector<Answer> warm =
      run(codegen::Precision::kDouble, q, "qp_warm", limits, with("#define FMPC_QP_WARM 1"));
  const std::vector<Answer> cold =
      run(codegen::Precision::kDouble, q, "qp_cold", limits, with("#define FMPC_QP_WARM 0"));
  ASSERT_EQ(warm.size(), q.size());
  ASSERT_EQ(cold.size(), q.size());
  for (std::size_t i = 0; i < q.size(); ++i) {
    ASSERT_EQ(warm[i].status, cold[i].status) << "query " << i;
    if (warm[i].status != 0) continue;
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(warm[i].v[k], cold[i].v[k], 1e-8) << "query " << i;
  }
}

// Edits of the C that make the facet walk fail at many region centres, for
// the cases that test what comes after it: no start beside x (a distance
// of 0 refuses every leaf's centre, so walks start from the seed grid), and
// walks of at most 2 regions.
const std::pair<std::string, std::string> kNoStartBeside = {"#define FMPC_NEAR_DIST 26",
                                                            "#define FMPC_NEAR_DIST 0"};
const std::pair<std::string, std::string> kShortWalk = {"#define FMPC_MAX_WALK 32",
                                                        "#define FMPC_MAX_WALK 2"};

TEST_P(CExport, WhereTheSubsetSearchMissesTheQpsOptimumAnswers) {
  const std::vector<Query> q = every_region();
  // No flips; and walks that fail at many centres (from the seed grid's
  // start, at most kShortWalk regions), since the start beside x finds
  // nearly every centre's region.
  const std::vector<Answer> a = run(
      codegen::Precision::kDouble, q, "no_flips", {},
      edit_defines(
          {{"#define FMPC_MAX_FLIPS 3", "#define FMPC_MAX_FLIPS 0"}, kNoStartBeside, kShortWalk}));
  ASSERT_EQ(a.size(), q.size());
  int missed = 0;  // answered from the QP's optimum: the region named does not hold x
  for (size_t i = 0; i < q.size(); ++i) {
    const int expected = mpc().locate_first_hit(q[i].x);
    ASSERT_EQ(a[i].status, expected >= 0 ? 0 : 1) << "query " << i;
    if (expected < 0) continue;
    ASSERT_GE(a[i].region, 0);
    ASSERT_LT(a[i].region, static_cast<long>(mpc().regions().size()));
    if (mpc().regions()[a[i].region].violation(q[i].x) > index::kBoundaryTolerance) ++missed;
    const double e = std::min(control_error(mpc(), q[i], expected, a[i]),
                              control_error(kkt_control(mpc(), expected, q[i]), a[i]));
    ASSERT_LE(e, 1e-8) << "query " << i << ", region " << expected << " answered as "
                       << a[i].region;
  }
  // The path is taken (else this case would test nothing new), where the
  // walk ever fails: on the Np = 1 store (35 regions) it never does.
  if (GetParam() >= 2) {
    EXPECT_GT(missed, 0);
  }
  std::printf("no flips: %d of %zu centres answered from the QP's optimum\n", missed, q.size());
}

// Float within its tolerances on the states of q (SPEC section 9: at most
// 0.2 % change status; v and thrust within 1e-3, roll and pitch where the
// thrust exceeds 0.5 m/s^2).
// thin (optional, per query): the query's region is thinner than float
// resolves (its Chebyshev radius is under kFloatResolution), so a status
// change there is within the precision's tolerance and is counted apart;
// so is one within kFloatResolution of the feasible set's boundary (a step
// that long along an axis changes the library's status), as
// scripts/embedded.sh counts it: SPEC section 2's tolerance (1e-7) is
// below float's resolution of x there. Measured on the Np = 1 store (35
// regions, most facets on that boundary): 43 such states of 13,500, each
// held by the library at 2e-8 to 1e-7 beyond the feasible set.
constexpr double kFloatResolution = 1e-6;
void expect_float_tolerances(const index::ExplicitMpc& mpc, const std::vector<Query>& q,
                             const std::vector<Answer>& a, const std::vector<bool>& thin = {});

TEST_P(CExport, FloatStaysWithinItsTolerances) {
  const std::vector<Query> q = workload();
  expect_float_tolerances(mpc(), q, run(codegen::Precision::kFloat, q, "float"));
}

TEST_P(CExport, FloatStaysWithinItsTolerancesAtEveryRegion) {
  const std::vector<Query> q = every_region();
  std::vector<bool> thin;
  for (const index::InteriorPoint& c : index::region_centres(mpc()))
    thin.push_back(c.radius >= 0 && c.radius < kFloatResolution);  // unsure: not exempt
  expect_float_tolerances(mpc(), q, run(codegen::Precision::kFloat, q, "float_every"), thin);
}

// At the walk's first turn back, in float, the least violated region it has
// tried answers where it holds x within the loose tolerance (fmpc_loose_at_turn,
// session 33), before the detour and the rest of the walk. Against the walk
// without it, at every region's centre and a point just inside a facet of
// each: the same status everywhere; where the answer differs, the region
// named holds x within float's resolution by the library's own test, and
// v, thrust, roll and pitch lie within float's 1e-3 of the other answer
// (FloatStaysWithinItsTolerancesAtEveryRegion compares the answers with the
// library's); and on the paper's store more queries are counted less than
// more.
TEST_P(CExport, TheWalksFirstTurnBackAnswersARegionHoldingXLoosely) {
  const std::vector<Query> q = every_region_and_a_facet_point();
  const auto without_turn = replace_once("    if (next == prev && !turned) {", "    if (0) {");
  const std::string driver = driver_within(codegen::kMaxInstructions);
  const std::vector<Answer> with = run(codegen::Precision::kFloat, q, "turn", {}, {}, driver);
  const std::vector<Answer> without =
      run(codegen::Precision::kFloat, q, "no_turn", {}, without_turn, driver);
  ASSERT_EQ(with.size(), q.size());
  ASSERT_EQ(without.size(), q.size());
  int differ = 0, fewer = 0, more = 0;
  double worst_violation = 0, worst_change = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    ASSERT_EQ(with[i].status, without[i].status) << "query " << i;
    fewer += with[i].spent < without[i].spent;
    more += with[i].spent > without[i].spent;
    if (with[i].status != 0 || with[i].region == without[i].region) continue;
    ++differ;
    ASSERT_GE(with[i].region, 0);
    ASSERT_LT(with[i].region, static_cast<long>(mpc().regions().size()));
    const double violation = mpc().regions()[with[i].region].violation(q[i].x);
    worst_violation = std::max(worst_violation, violation);
    ASSERT_LE(violation, kFloatResolution) << "query " << i << ", region " << with[i].region;
    index::Control other;
    for (int k = 0; k < 3; ++k) other.v(k) = without[i].v[k];
    other.u = {without[i].thrust, without[i].roll, without[i].pitch};
    const double change = control_error(other, with[i], kFloatApexThrust);
    worst_change = std::max(worst_change, change);
    ASSERT_LE(change, 1e-3) << "query " << i << ", region " << with[i].region;
  }
  std::printf(
      "the walk's first turn back: %d of %zu answers name another region (violated by at most "
      "%.2g, controls within %.2g), %d queries counted less, %d more\n",
      differ, q.size(), worst_violation, worst_change, fewer, more);
  if (GetParam() == 3) {
    EXPECT_GT(fewer, more);
  }
}

// Float's loose answer takes a region that holds x within float's
// resolution (FMPC_LOOSE_TOL, 1e-6), but keeps states beyond the feasible
// set, which the library calls outside, out: X's box is compared at the
// library's tolerance, and where K's supporting half-spaces put a state
// beyond by more than float's rounding of them (FMPC_K_ROUNDING) the loose
// answer takes the library's tolerance. States are placed along the normal
// of a boundary facet of each region (the facet its centre's ray along the
// normal leaves through, no region across by the move rule), 2e-6 and 5e-7
// beyond it and inside it. Away from the feasible set's boundary (more than
// float's resolution from it, where either status may hold) float changes
// the status of at most 0.2 % of them, as everywhere (on the paper's store
// 9 of 53,908; 17 with the library's loose tolerance, 1e-7). And 5e-7
// beyond, where either may hold, K's rows keep at least two thirds of the
// states that the loose answer alone would let in outside (on the paper's
// store 258 let in of the 10,558 the library calls outside, against 5,062
// with the rows not consulted: FMPC_K_ROUNDING past any excess).
TEST_P(CExport, FloatKeepsStatesBeyondTheFeasibleSetOutside) {
  constexpr double kNear = 5e-7;
  std::vector<double> side;  // signed distance beyond the facet
  const std::vector<Query> q = along_boundary_facets({2e-6, -2e-6, kNear, -kNear}, &side);
  ASSERT_GE(q.size(), 40u);
  std::vector<bool> held(q.size());
  for (std::size_t i = 0; i < q.size(); ++i) held[i] = mpc().locate_first_hit(q[i].x) >= 0;
  const auto locator = index::make_locator("rtree", mpc());
  // Status changes away from the boundary; the near states beyond that the
  // library calls outside, and how many of them float answers.
  auto count = [&](const std::vector<Answer>& a, int* changed, int* near_out, int* let_in) {
    ASSERT_EQ(a.size(), q.size());
    *changed = *near_out = *let_in = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      const bool answered = a[i].status == 0;
      if (answered != held[i] &&
          !index::near_feasible_boundary(*locator, q[i].x, held[i], kFloatResolution))
        ++*changed;
      if (side[i] == kNear && !held[i]) {
        ++*near_out;
        *let_in += answered;
      }
    }
  };
  int changed = 0, near_out = 0, let_in = 0;
  count(run(codegen::Precision::kFloat, q, "float_beyond"), &changed, &near_out, &let_in);
  int ungated_changed = 0, ungated_out = 0, ungated_in = 0;
  count(run(codegen::Precision::kFloat, q, "float_beyond_ungated", {},
            [](std::string* c) { set_define(c, "FMPC_K_ROUNDING", "1e30f"); }),
        &ungated_changed, &ungated_out, &ungated_in);
  EXPECT_LE(changed, static_cast<int>(q.size()) / 500) << "of " << q.size();
  EXPECT_GT(near_out, 0);
  EXPECT_LE(3 * let_in, ungated_in)
      << let_in << " let in, " << ungated_in << " without K's rows, of " << near_out;
  std::printf(
      "%zu states along boundary facets: %d status changes away from the boundary; %g beyond, "
      "%d the library calls outside, %d of them answered (%d with K's rows not consulted)\n",
      q.size(), changed, kNear, near_out, let_in, ungated_in);
}

// The QP relaxed by K's margin (fmpc_within_margin), the last try before a
// state is called outside: where float's QP proves infeasible a state that
// lies inside the feasible set by less than float's resolution, the QP
// with every row relaxed by FMPC_OUTSIDE_MARGIN names the candidates, and
// the one found holds x by its exact test at x. States just inside a
// boundary facet of each region (as FloatKeepsStatesBeyondTheFeasibleSetOutside
// places them, 1e-7 to 1e-6 inside), walks that fail at many of them (as
// above), float: with the relaxed QP no more states are lost than without
// it, fewer where it is taken (the paper's store), every state it answers is
// one the library holds, and every answer holds x within float's
// resolution, with v within 1e-3 of the library's law.
TEST_P(CExport, TheQpRelaxedByKsMarginAnswersWhereFloatsQpProvedInfeasibility) {
  const std::vector<Query> q = along_boundary_facets({-1e-7, -3e-7, -1e-6});
  ASSERT_GE(q.size(), 30u);
  const std::string call = "  if (qp == 0) {\n    r = fmpc_within_margin(";
  const auto search = [&](bool relaxed) {
    return [relaxed, call](std::string* c) {
      edit_defines({kNoStartBeside, kShortWalk})(c);
      const std::size_t at = c->find(call);
      ASSERT_NE(at, std::string::npos);
      if (!relaxed) c->replace(at, call.size(), "  if (0) {\n    r = fmpc_within_margin(");
    };
  };
  const std::vector<Answer> with =
      run(codegen::Precision::kFloat, q, "within_margin", {}, search(true));
  const std::vector<Answer> without =
      run(codegen::Precision::kFloat, q, "no_margin", {}, search(false));
  ASSERT_EQ(with.size(), q.size());
  ASSERT_EQ(without.size(), q.size());
  int lost_with = 0, lost_without = 0, held = 0, relaxed = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    const int expected = mpc().locate_first_hit(q[i].x);
    held += expected >= 0;
    lost_with += expected >= 0 && with[i].status != 0;
    lost_without += expected >= 0 && without[i].status != 0;
    if (without[i].status == 0) {
      // It runs only where the search would otherwise call x outside.
      ASSERT_EQ(with[i].status, 0) << "query " << i;
      ASSERT_EQ(with[i].region, without[i].region) << "query " << i;
      for (int k = 0; k < 3; ++k) ASSERT_EQ(with[i].v[k], without[i].v[k]) << "query " << i;
      continue;
    }
    if (with[i].status != 0) continue;
    ++relaxed;
    ASSERT_GE(expected, 0) << "query " << i << ": the library calls it outside";
    ASSERT_LE(mpc().regions()[with[i].region].violation(q[i].x), kFloatResolution) << "query " << i;
    index::Control law;
    mpc().control_in(expected, q[i].x, q[i].psi, &law);
    ASSERT_LE(control_error(law, with[i], kFloatApexThrust), 1e-3) << "query " << i;
  }
  std::printf(
      "%zu states just inside boundary facets, %d held: %d called outside, %d without "
      "the QP relaxed by K's margin (%d answered by it)\n",
      q.size(), held, lost_with, lost_without, relaxed);
  EXPECT_LE(lost_with, lost_without);
  if (GetParam() == 3) {
    EXPECT_LT(lost_with, lost_without);
  }
}

// The regions whose active set float cannot factor (a pivot of the
// runtime's Cholesky, from the Gram table rounded to float, below its
// tolerance: on the paper's store 8 slivers 0.9 long and 5e-7 thin, with
// gains of 1e5) are stored with their rows and law in two floats each, and
// float answers them as the library does anywhere in them: at their centres
// and at points along each sliver (up to 80 % of its chord from the centre
// either way along its long directions), each rounded to float and kept
// where the library says the region holds it by more than 5e-8: every one
// answered by the region, with v within 1e-6 of its law. Until session 26
// float answered none of their states; in session 26, 2 of 479 were
// answered by a region beside whose float test held them within float's
// resolution (and its law 3e-3 away): a stored region holding x now
// answers, whichever region the search found.
TEST_P(CExport, FloatAnswersTheRegionsItCannotFactorFromTheirStoredRows) {
  auto code = codegen::export_c(mpc(), codegen::Precision::kFloat, "test store");
  ASSERT_TRUE(code);
  const std::vector<int>& stored = code.value().stored_regions;
  if (GetParam() == 3) {
    EXPECT_EQ(stored.size(), 8u);
  }
  auto in_double = codegen::export_c(mpc(), codegen::Precision::kDouble, "test store");
  ASSERT_TRUE(in_double);
  EXPECT_TRUE(in_double.value().stored_regions.empty());
  if (stored.empty()) GTEST_SKIP() << "float factors every region of this store";
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc());
  std::mt19937_64 rng(26);
  std::normal_distribution<double> normal;
  std::vector<Query> q;
  std::vector<int> region;
  for (const int r : stored) {
    // Along the sliver: its long directions are those its rows hardly see
    // (the right singular vectors of H with the least singular values), and
    // a state up to 80 % of the chord from the centre either way keeps a
    // fifth of the centre's slack on every row.
    const index::Region reg = mpc().region(r);
    const index::StateVector c = centres[static_cast<std::size_t>(r)].x;
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(reg.H), Eigen::ComputeFullV);
    std::uniform_real_distribution<double> unit(-0.8, 0.8);
    for (int k = 0; k < 60; ++k) {
      index::StateVector d = index::StateVector::Zero();
      for (int j = 3; j < 6; ++j) d += normal(rng) * svd.matrixV().col(j);
      double ahead = INFINITY, behind = INFINITY;
      for (Eigen::Index f = 0; f < reg.H.rows(); ++f) {
        const double rise = reg.H.row(f).dot(d), slack = reg.h(f) - reg.H.row(f).dot(c);
        if (rise > 0) ahead = std::min(ahead, slack / rise);
        if (rise < 0) behind = std::min(behind, -slack / rise);
      }
      const double u = k == 0 ? 0.0 : unit(rng);
      const index::StateVector x =
          index::rounded_to_float(index::StateVector(c + (u > 0 ? u * ahead : u * behind) * d));
      if (!(reg.violation(x) < -5e-8)) continue;
      q.push_back({x, 0.3, -1});
      region.push_back(r);
    }
  }
  // How far the states lie from their region's centre (X's units).
  double farthest = 0.0;
  for (std::size_t i = 0; i < q.size(); ++i)
    farthest = std::max(farthest, (q[i].x - centres[static_cast<std::size_t>(region[i])].x).norm());
  EXPECT_GT(farthest, 0.01);
  ASSERT_GE(q.size(), stored.size() * 10);
  const std::vector<Answer> a = run(codegen::Precision::kFloat, q, "float_stored");
  ASSERT_EQ(a.size(), q.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    ASSERT_EQ(a[i].status, 0) << "query " << i << " in region " << region[i]
                              << ", x = " << q[i].x.transpose().format(kFull);
    ASSERT_EQ(a[i].region, region[i]) << "query " << i;
    index::Control c;
    mpc().control_in(region[i], q[i].x, q[i].psi, &c);
    for (int j = 0; j < 3; ++j) worst = std::max(worst, std::abs(c.v(j) - a[i].v[j]));
  }
  EXPECT_LE(worst, 1e-6);
  std::printf(
      "%zu stored regions, %zu states up to %.2g from a centre, each answered by its region "
      "within %.2g of the library's v\n",
      stored.size(), q.size(), farthest, worst);
}

// fmpc_evaluate takes any finite yaw, and the float export reduces it by
// pi/2 itself (fmpc_sincos in codegen/runtime/answer.inc: exactly, at one
// cost for every psi, where libm's reduction of a large angle is longer):
// at yaws of every size, near multiples of pi/2 and at the largest floats,
// both precisions give the library's answer at those yaws. Each yaw is a
// float, so that both exports see the same angle (rounding 1e30 to float
// moves it by 1e23 radians).
TEST_P(CExport, EveryFiniteYawGivesTheLibrarysAnswer) {
  // Below 128 the yaw is reduced by pi/2 in two parts, beyond it exactly.
  const std::vector<double> yaws = {
      0.7853982,  -1.5707964, 3.1415927, 4.712389, 100.53096, 127.99999, -128.0, 201.06194,
      -804.24774, 12345.678,  -2.0e9,    1.0e14,   7.0e20,    -1.0e30,   3.0e38, -3.4028235e38};
  std::vector<Query> q;
  const std::vector<Query> centres = every_region();
  for (std::size_t i = 0; i < centres.size(); i += 1 + centres.size() / 50) {
    for (const double yaw : yaws) q.push_back({centres[i].x, static_cast<float>(yaw), -1});
  }
  expect_library_answers(mpc(), q, run(codegen::Precision::kDouble, q, "double_yaw"));
  expect_float_tolerances(mpc(), q, run(codegen::Precision::kFloat, q, "float_yaw"));
}

void expect_float_tolerances(const index::ExplicitMpc& mpc, const std::vector<Query>& q,
                             const std::vector<Answer>& a, const std::vector<bool>& thin) {
  ASSERT_EQ(a.size(), q.size());
  int changed = 0, lost = 0, off = 0, thin_changed = 0, boundary_changed = 0;
  double worst = 0.0;
  const auto locator = index::make_locator("rtree", mpc);
  for (size_t i = 0; i < q.size(); ++i) {
    // The library at the state float is given (x and psi rounded to float,
    // as the driver passes them): across a region 5e-7 thin with gains of
    // 1e5 (the ones float cannot factor) rounding x alone moves v by 4e-3.
    const Query qf{index::rounded_to_float(q[i].x), index::rounded_to_float(q[i].psi), q[i].hint};
    const int expected = mpc.locate_first_hit(qf.x);
    if (a[i].status != (expected >= 0 ? 0 : 1)) {
      if (i < thin.size() && thin[i]) {
        ++thin_changed;
        continue;
      }
      if (index::near_feasible_boundary(*locator, qf.x, expected >= 0, kFloatResolution)) {
        ++boundary_changed;
        continue;
      }
      ++changed;
      if (expected >= 0) ++lost;
      continue;
    }
    if (expected < 0) continue;
    const double e = control_error(kkt_control(mpc, expected, qf), a[i], kFloatApexThrust);
    worst = std::max(worst, e);
    if (e > 1e-3) {
      ++off;
      ADD_FAILURE() << "query " << i << ": control off by " << e << " (region " << expected
                    << ", answered " << a[i].region << "), x = " << q[i].x.transpose().format(kFull)
                    << ", psi = " << q[i].psi;
    }
  }
  EXPECT_LE(changed, static_cast<int>(q.size()) / 500) << changed << " of " << q.size();
  std::printf(
      "float: %d of %zu states changed status (%d inside became outside; %d more in regions "
      "thinner than %g, %d more within it of the feasible set's boundary); worst control error "
      "%.3g\n",
      changed, q.size(), lost, thin_changed, kFloatResolution, boundary_changed, worst);
}

TEST_P(CExport, NonFiniteInputIsInvalidAndLeavesTheOutputAlone) {
  std::vector<Query> q;
  for (int i = 0; i < 7; ++i) {
    Query e;
    e.x = index::StateVector::Zero();
    if (i < 6) {
      e.x(i) = i % 2 ? INFINITY : NAN;
    } else {
      e.psi = NAN;
    }
    q.push_back(e);
  }
  for (auto p : {codegen::Precision::kDouble, codegen::Precision::kFloat}) {
    const std::vector<Answer> a = run(p, q, "invalid");
    ASSERT_EQ(a.size(), q.size());
    for (const Answer& r : a) {
      EXPECT_EQ(r.status, 2);
      EXPECT_EQ(r.region, -7);  // the driver's sentinel: out untouched
    }
  }
}

// A query's allowance only ever turns an answer into FMPC_OUTSIDE, out
// untouched, and says so: fmpc_evaluate_within at every region's centre,
// against fmpc_evaluate. With the stated bound as the allowance, every
// answer is fmpc_evaluate's, none runs out, and each is counted at most the
// bound and at least what every query pays. With no more than every query
// pays, no region is tested: every centre runs out, outside. With one walk
// step's worth, each centre that does not run out gets fmpc_evaluate's
// answer bit for bit, and each that does is outside; some (those the first
// region tried does not hold) run out. Non-finite input is still invalid,
// and counted what every query pays.
TEST_P(CExport, AQueryOutOfItsAllowanceIsOutsideAndSaysSo) {
  std::vector<Query> q = every_region();
  const std::size_t centres = q.size();
  Query bad;
  bad.x = index::StateVector::Zero();
  bad.x(2) = NAN;
  q.push_back(bad);
  const codegen::StepCosts costs;
  const long long bound =
      codegen::export_c(mpc(), codegen::Precision::kFloat, "bound").value().worst_case.instructions;
  // A test of a region with one active row: the hub and the regions of
  // one row can pay for their first test, the others cannot (the walk pays
  // a step's move after its test since session 35, so none can move on).
  const long long one_step = codegen::always_paid() + codegen::test_cost(costs, 1);
  const auto with = [&](const std::string& tag, long long allowance) {
    return run(codegen::Precision::kFloat, q, tag, {}, {}, driver_within(allowance));
  };
  const std::vector<Answer> plain = run(codegen::Precision::kFloat, q, "allowance_plain");
  const std::vector<Answer> full = with("allowance_full", 2147483647LL);
  const std::vector<Answer> none = with("allowance_none", codegen::always_paid());
  const std::vector<Answer> one = with("allowance_one", one_step);
  ASSERT_EQ(plain.size(), q.size());
  ASSERT_EQ(full.size(), q.size());
  ASSERT_EQ(none.size(), q.size());
  ASSERT_EQ(one.size(), q.size());
  const auto same = [](const Answer& a, const Answer& b, std::size_t i) {
    ASSERT_EQ(a.status, b.status) << "query " << i;
    ASSERT_EQ(a.region, b.region) << "query " << i;
    for (int k = 0; k < 3; ++k) ASSERT_EQ(a.v[k], b.v[k]) << "query " << i;
    ASSERT_EQ(a.thrust, b.thrust) << "query " << i;
  };
  int ran_out = 0;
  for (std::size_t i = 0; i < centres; ++i) {
    same(full[i], plain[i], i);
    EXPECT_EQ(full[i].out_of_allowance, 0) << "query " << i;
    EXPECT_LE(full[i].spent, bound) << "query " << i;
    EXPECT_GE(full[i].spent, codegen::always_paid()) << "query " << i;
    EXPECT_EQ(none[i].status, 1) << "query " << i;
    EXPECT_EQ(none[i].region, -7) << "query " << i;  // the driver's sentinel: out untouched
    EXPECT_EQ(none[i].out_of_allowance, 1) << "query " << i;
    if (one[i].out_of_allowance == 1) {
      ++ran_out;
      EXPECT_EQ(one[i].status, 1) << "query " << i;
      EXPECT_EQ(one[i].region, -7) << "query " << i;
      EXPECT_EQ(one[i].spent, one_step) << "query " << i;
      continue;
    }
    ASSERT_EQ(one[i].out_of_allowance, 0) << "query " << i;
    EXPECT_LE(one[i].spent, one_step) << "query " << i;
    same(one[i], plain[i], i);
  }
  EXPECT_GT(ran_out, 0);
  EXPECT_LT(ran_out, static_cast<int>(centres));
  for (const std::vector<Answer>* a : {&plain, &full, &none, &one}) EXPECT_EQ(a->back().status, 2);
  EXPECT_EQ(full.back().spent, codegen::always_paid());
  EXPECT_EQ(full.back().out_of_allowance, 0);
}

TEST_P(CExport, TheHeaderNamesTheStoreAndPrecision) {
  auto code = codegen::export_c(mpc(), codegen::Precision::kFloat, "some.fmpc");
  ASSERT_TRUE(code);
  // Spelled out here, not by index::checksum_text: the test holds the format.
  char checksum[32];
  std::snprintf(checksum, sizeof checksum, "%016llx",
                static_cast<unsigned long long>(mpc().file_info().checksum));
  EXPECT_NE(code.value().header.find(checksum), std::string::npos);
  EXPECT_NE(code.value().header.find("precision: float"), std::string::npos);
  EXPECT_NE(code.value().header.find("typedef float fmpc_real;"), std::string::npos);
  EXPECT_EQ(code.value().source.find("malloc"), std::string::npos);
}

// scripts/embedded.sh reads the step marks' maxima by index and names them
// by export --json's step_costs: the runtime's FMPC_STEP_* enum must list
// the steps step_limits costs, in its order, and each step must be marked
// where it starts, so that the board times it, and costed in the C as the
// bound costs it (what a search pays from a query's allowance, which is the
// bound). Every cost is positive, and the bound is at least the walk's
// limit times one steering test and a move.
TEST_P(CExport, TheStepMarksAreTheStepsTheBoundCosts) {
  auto code = codegen::export_c(mpc(), codegen::Precision::kFloat, "some.fmpc");
  ASSERT_TRUE(code);
  const std::string& c = code.value().source;
  const std::size_t at = c.find("enum {\n  FMPC_STEP_");
  ASSERT_NE(at, std::string::npos);
  const std::size_t end = c.find("FMPC_STEP_TEST_ROWS,", at);
  ASSERT_NE(end, std::string::npos);
  std::vector<std::string> marks;
  for (std::size_t p = c.find("FMPC_STEP_", at); p < end; p = c.find("FMPC_STEP_", p + 1)) {
    const std::size_t e = c.find(',', p);
    marks.push_back(c.substr(p + 10, e - p - 10));
  }
  // Then two families, a step each by the active rows, 0 to nz: a region
  // test (test_rows_0 ...) and a steering test up to its decision to refine
  // (steer_rows_0 ..., session 35), each costed in the C's table by rows.
  EXPECT_NE(c.find("  FMPC_STEP_TEST_ROWS,", at), std::string::npos);
  EXPECT_NE(c.find("  FMPC_STEP_STEER_ROWS = FMPC_STEP_TEST_ROWS + FMPC_NZ + 1,\n", at),
            std::string::npos);
  EXPECT_NE(c.find("  FMPC_STEPS = FMPC_STEP_STEER_ROWS + FMPC_NZ + 1\n", at), std::string::npos);
  EXPECT_NE(c.find("FMPC_MARK(FMPC_STEP_TEST_ROWS + rows, 1)"), std::string::npos);
  EXPECT_NE(c.find("FMPC_MARK(FMPC_STEP_STEER_ROWS + rows, 1)"), std::string::npos);
  const std::vector<codegen::StepLimit>& steps = code.value().step_costs;
  const int nz = 3 * GetParam();  // three decisions a step of the horizon
  ASSERT_FALSE(marks.empty());
  ASSERT_EQ(marks.size() + 2 * (nz + 1), steps.size());
  std::string by_rows[2] = {"fmpc_cost_test_rows[FMPC_NZ + 1] = {",
                            "fmpc_cost_steer_rows[FMPC_NZ + 1] = {"};
  for (std::size_t i = 0; i < steps.size(); ++i) {
    std::string name = steps[i].name;
    for (char& ch : name) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    EXPECT_GT(steps[i].instructions, 0) << name;
    if (i < marks.size()) {
      EXPECT_EQ(marks[i], name) << "step " << i;
      EXPECT_NE(c.find("FMPC_MARK(FMPC_STEP_" + name + ", 1)"), std::string::npos) << name;
    } else {
      const int family = static_cast<int>(i - marks.size()) / (nz + 1);
      const int rows = static_cast<int>(i - marks.size()) % (nz + 1);
      EXPECT_EQ(name, (family == 0 ? "TEST_ROWS_" : "STEER_ROWS_") + std::to_string(rows))
          << "step " << i;
      // At most the test the bound counts, rising with the rows; a steering
      // test's part at most the whole test of as many rows.
      EXPECT_LE(steps[i].instructions, steps[0].instructions) << name;
      if (rows > 0) {
        EXPECT_GT(steps[i].instructions, steps[i - 1].instructions) << name;
      }
      if (family == 1) {
        EXPECT_LE(steps[i].instructions, steps[i - (nz + 1)].instructions) << name;
      }
      by_rows[family] += std::to_string(steps[i].instructions) + ", ";
    }
    // What the searches pay for the step from a query's allowance.
    EXPECT_NE(
        c.find("#define FMPC_COST_" + name + " " + std::to_string(steps[i].instructions) + "\n"),
        std::string::npos)
        << name;
  }
  for (const std::string& table : by_rows) {
    EXPECT_NE(c.find(table + "};\n"), std::string::npos) << table;
  }
  EXPECT_NE(code.value().header.find("#define FMPC_MAX_INSTRUCTIONS " +
                                     std::to_string(code.value().worst_case.instructions) + "\n"),
            std::string::npos);
  // A walk at its limit of steering tests at their most, each with a move.
  ASSERT_EQ(steps[2].name, "move");
  EXPECT_GE(code.value().worst_case.instructions,
            codegen::kMaxWalk * (steps.back().instructions + steps[2].instructions));
}

// The build with step marks of scripts/embedded.sh also runs every step
// the bound counts on its longest path at the region that answered each
// query (fmpc_longest_paths, codegen/runtime/longest_paths.inc), so that
// the board times each step's worst case at every region the workload
// names. At every region's centre and a point just inside a facet of each:
// it runs (the region's set is independent), marks every step (of the
// tests by active rows, its region's own count), and at some
// of those points (within FMPC_STEER_TOL of the region's boundary) takes
// the steering test's longest way. The flight build has none of it.
TEST_P(CExport, TheLongestPathsRunEveryStepAtEveryRegion) {
  auto code = codegen::export_c(mpc(), codegen::Precision::kFloat, "some.fmpc");
  ASSERT_TRUE(code);
  const std::string& c = code.value().source;
  ASSERT_NE(c.find("#ifdef FMPC_LONGEST_PATHS"), std::string::npos);
  EXPECT_LT(c.find("#ifdef FMPC_LONGEST_PATHS"), c.find("fmpc_longest_paths("));
  // Every step, of each family by active rows (the last steps: the tests,
  // then the steering tests, 0 to nz rows each) the one of the region's
  // own count; a stored region's test at the stored regions only.
  const std::size_t by_rows = 3 * GetParam() + 1;
  const std::vector<codegen::StepLimit>& steps = code.value().step_costs;
  const std::size_t singles = steps.size() - 2 * by_rows;
  const auto stored_step = std::find_if(steps.begin(), steps.end(),
                                        [](const auto& s) { return s.name == "stored_test"; });
  ASSERT_NE(stored_step, steps.end());
  const unsigned long stored_bit = 1ul << (stored_step - steps.begin());
  const unsigned long every_step = ((1ul << singles) - 1) & ~stored_bit;
  const std::vector<int>& stored = code.value().stored_regions;
  const std::vector<Query> q = every_region_and_a_facet_point();
  const std::vector<Answer> a = run(
      codegen::Precision::kFloat, q, "longest", {},
      [](std::string* c) {
        c->insert(0,
                  "#define FMPC_LONGEST_PATHS\n#define FMPC_MARK(step, phase) "
                  "fmpc_mark(step, phase)\n");
      },
      std::string("#define TEST_LONGEST_PATHS\n") + kDriver);
  ASSERT_EQ(a.size(), q.size());
  int answered = 0, steering = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (a[i].status != 0) continue;
    ++answered;
    EXPECT_GE(a[i].spent, 1) << "point " << i << ", region " << a[i].region;
    const std::size_t rows = mpc().region(a[i].region).active.size();
    const bool is_stored = std::count(stored.begin(), stored.end(), a[i].region) > 0;
    EXPECT_EQ(static_cast<unsigned long>(a[i].out_of_allowance),
              every_step | (is_stored ? stored_bit : 0) | 1ul << (singles + rows) |
                  1ul << (singles + by_rows + rows))
        << "point " << i;
    steering += a[i].spent == 2;
  }
  EXPECT_GT(answered, static_cast<int>(q.size()) * 99 / 100);
  EXPECT_GT(steering, 0);
  std::printf("longest paths: run at %d of %zu points, the steering test's at %d\n", answered,
              q.size(), steering);
}

// The runtime's look-up of a walk exception (fmpc_across: region r's run
// from fmpc_exc_base[r / block] + fmpc_exc_offset[r], rows ascending), done
// here on the exporter's layout: row's region across, or -1.
int exception_across(const codegen::internal::ExceptionLayout& t,
                     const std::vector<uint16_t>& across, int region, int row) {
  const int block = region / t.block;
  uint32_t e = t.base[block] + t.offset[region];
  const uint32_t end =
      (region + 1) % t.block ? t.base[block] + t.offset[region + 1] : t.base[block + 1];
  for (; e < end && t.row[e] <= row; ++e) {
    if (t.row[e] == row) return across[e];
  }
  return -1;
}

// The bound's arithmetic (worst_case.hpp), on the paper store's shape: an
// allowance caps the loop limits' bound and never raises it (0: none); what
// every query pays is the start beside x and the answer; and each cost
// counts as often as the runtime can pay it: a QP iteration 102 times (its
// first scan, then 100 iterations of a step and the scan after it, and the
// subset search's scan for the tight rows, paid as one), a walk step's test
// and move kMaxWalk times.
TEST(CExportBound, TheAllowanceCapsTheLoopLimitsBound) {
  const int m = 60, nz = 9, facets = 36, krows = 282;
  const codegen::StepCosts costs;
  const codegen::WorstCase limits = codegen::worst_case(m, nz, facets, krows, false, costs);
  EXPECT_EQ(limits.instructions, limits.by_limits);
  EXPECT_EQ(codegen::worst_case(m, nz, facets, krows, false, costs, 0).instructions,
            limits.by_limits);
  EXPECT_EQ(codegen::worst_case(m, nz, facets, krows, false, costs, 100000).instructions, 100000);
  EXPECT_EQ(codegen::worst_case(m, nz, facets, krows, false, costs, 100000).by_limits,
            limits.by_limits);
  EXPECT_EQ(codegen::worst_case(m, nz, facets, krows, false, costs, 1LL << 40).instructions,
            limits.by_limits);
  EXPECT_EQ(codegen::always_paid(costs), costs.near_seed + costs.answer);
  const auto by_limits_with = [&](auto change) {
    codegen::StepCosts c = costs;
    change(c);
    return codegen::worst_case(m, nz, facets, krows, false, c).by_limits;
  };
  // Twice (the QP, and the QP relaxed by K's margin where it proved x
  // infeasible): its first scan, kMaxQpIterations iterations, and the
  // subset search's scan for the tight rows, paid as one.
  EXPECT_EQ(by_limits_with([](codegen::StepCosts& c) { c.qp_iteration += 1; }) - limits.by_limits,
            2 * (codegen::kMaxQpIterations + 2));
  // A move is one find without the swap search, so a find counts once per
  // walk step, per detour set and per subset set as well.
  const long long finds =
      by_limits_with([](codegen::StepCosts& c) { c.find += 1; }) - limits.by_limits;
  EXPECT_GE(finds, codegen::kMaxWalk);
  EXPECT_EQ(by_limits_with([](codegen::StepCosts& c) { c.near_seed += 1; }) - limits.by_limits, 1);
  EXPECT_EQ(by_limits_with([](codegen::StepCosts& c) { c.answer += 1; }) - limits.by_limits, 1);
  EXPECT_EQ(by_limits_with([](codegen::StepCosts& c) { c.half_space += 1; }) - limits.by_limits,
            krows);
  // The loose answer's scaled test: each region kept, three times (after a
  // failed walk, after the QP, after the QP relaxed by K's margin), a state
  // clipped into X once at itself, and in float one more at the walk's
  // first turn back.
  EXPECT_EQ(by_limits_with([](codegen::StepCosts& c) { c.scaled_test += 1; }) - limits.by_limits,
            3 * codegen::kNearest + 2);
  // The regions float cannot factor are scanned once a query (after a
  // failed walk, or else after another region is found): their boxes a
  // find's worth each kStoredBoxesPerFind, each region tested by its
  // stored rows (a step of its own since session 36).
  const int per_find = codegen::kStoredBoxesPerFind;
  const codegen::WorstCase stored =
      codegen::worst_case(m, nz, facets, krows, false, costs, 0, per_find);
  EXPECT_EQ(stored.by_limits - limits.by_limits, costs.find + per_find * costs.stored_test);
  EXPECT_EQ(stored.kkt_solves - limits.kkt_solves, per_find);
  const codegen::WorstCase more =
      codegen::worst_case(m, nz, facets, krows, false, costs, 0, per_find + 1);
  EXPECT_EQ(more.by_limits - stored.by_limits, costs.find + costs.stored_test);
}

// Every entry is found in its region's run and no other (facet, region)
// is, for a layout of 16 regions a block and for one whose runs do not fit
// a byte's offsets in blocks of 16 (two regions holding 300 entries),
// where the layout takes smaller blocks.
TEST(CExportTables, TheExceptionLayoutFindsEveryEntryInItsRegionsRunAndNoOther) {
  for (const int crowded : {0, 150}) {
    std::map<std::pair<int, int>, uint16_t> truth;
    const int regions = 101;  // not a multiple of any block: the last is partial
    for (int r = 0; r < regions; ++r) {
      const int rows = r == 40 || r == 41 ? crowded : (r * 7) % 5;
      for (int k = 0; k < rows; ++k) truth[{r, (k * 37 + r) % 251}] = static_cast<uint16_t>(r + k);
    }
    std::vector<uint32_t> keys;
    std::vector<uint16_t> across;
    for (const auto& [at, to] : truth) {
      keys.push_back(static_cast<uint32_t>(at.first) * 256u + static_cast<uint32_t>(at.second));
      across.push_back(to);
    }
    const codegen::internal::ExceptionLayout t = codegen::internal::exception_layout(keys, regions);
    // Regions 40 and 41 hold 300 entries: in a block of 4 region 42's
    // offset would be 300.
    EXPECT_EQ(t.block, crowded ? 2 : 16);
    ASSERT_EQ(t.offset.size(), static_cast<std::size_t>(regions) + 1);
    EXPECT_EQ(t.bytes(), 4 * t.base.size() + t.offset.size() + 3 * keys.size());
    for (int r = 0; r < regions; ++r) {
      for (int row = 0; row < 256; ++row) {
        const auto it = truth.find({r, row});
        ASSERT_EQ(exception_across(t, across, r, row), it == truth.end() ? -1 : it->second)
            << "region " << r << " row " << row;
      }
    }
  }
}

// The C's M by its nonzeros rebuilds M exactly: each row's entries in
// ascending columns, no zero kept (a negative zero is a zero), every
// nonzero kept however small, and empty rows (first repeats).
TEST(CExportTables, TheSparseRowsOfAMatrixAreItsNonzerosInOrder) {
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(5, 9);
  m(0, 0) = 1.5;
  m(0, 8) = -2.0;
  m(1, 3) = 1e-300;  // tiny, not zero: kept
  m(1, 4) = -0.0;    // a zero: left out
  m(3, 1) = 4.0;
  m(3, 2) = 5.0;
  m(3, 7) = -6.0;
  m(4, 5) = 3.25;  // row 2 stays empty
  const codegen::internal::SparseRows s = codegen::internal::sparse_rows(m);
  ASSERT_EQ(s.first, (std::vector<uint16_t>{0, 2, 3, 3, 6, 7}));
  ASSERT_EQ(s.col, (std::vector<uint8_t>{0, 8, 3, 1, 2, 7, 5}));
  ASSERT_EQ(s.val.size(), s.col.size());
  Eigen::MatrixXd back = Eigen::MatrixXd::Zero(5, 9);
  for (int i = 0; i < 5; ++i) {
    for (int p = s.first[i]; p < s.first[i + 1]; ++p) {
      if (p > s.first[i]) {
        EXPECT_LT(s.col[p - 1], s.col[p]);
      }
      back(i, s.col[p]) = s.val[p];
    }
  }
  EXPECT_TRUE((back.array() == m.array()).all());
}

// The paper's store (Np = 3), Np = 2 and Np = 1; under the sanitizers,
// where building the paper's store takes minutes, Np = 2 and Np = 1 only.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
INSTANTIATE_TEST_SUITE_P(Stores, CExport, ::testing::Values(1, 2));
#else
INSTANTIATE_TEST_SUITE_P(Stores, CExport, ::testing::Values(1, 2, 3));
#endif

}  // namespace
}  // namespace flatmpc
