// The C export of the other problem kinds (fmpc_solve, SPEC section 13)
// against ExplicitSolution::solve, its oracle: both precisions compiled with
// the host's C compiler under -std=c99 -pedantic -Wall -Wextra -Werror and run
// at every region's Chebyshev centre, at uniform parameters of the domain
// (feasible or not) and at non-finite ones.
//   double: the same status everywhere; z within 1e-9 (relative above 1);
//   float:  at most 0.2 % of the states change status; z within 1e-3
//           (relative above 1); non-finite input FMPC_INVALID, out untouched.
// Problems: the peers' test problems of data/ and a random 4-parameter mpQP.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "c_driver.hpp"
#include "flatmpc/codegen/c_solve_export.hpp"
#include "flatmpc/partition/builder.hpp"
#include "flatmpc/partition/config.hpp"
#include "flatmpc/partition/lp.hpp"

namespace flatmpc {
namespace {

constexpr const char* kDriver = R"C(
#include <stdio.h>
#include "flatmpc_controller.h"
/* One parameter a line (FMPC_NTHETA numbers); one answer a line: status,
   then the FMPC_NOUT outputs (-7 where fmpc_solve left them untouched). */
int main(int argc, char **argv) {
  FILE *in, *out;
  double t[FMPC_NTHETA];
  if (argc < 3) return 2;
  in = fopen(argv[1], "r");
  out = fopen(argv[2], "w");
  if (!in || !out) return 2;
  for (;;) {
    fmpc_real theta[FMPC_NTHETA], z[FMPC_NOUT];
    int i, status;
    for (i = 0; i < FMPC_NTHETA; ++i) {
      if (fscanf(in, "%lf", &t[i]) != 1) break;
      theta[i] = (fmpc_real)t[i];
    }
    if (i < FMPC_NTHETA) break;
    for (i = 0; i < FMPC_NOUT; ++i) z[i] = -7;
    status = fmpc_solve(theta, z);
    fprintf(out, "%d", status);
    for (i = 0; i < FMPC_NOUT; ++i) fprintf(out, " %.17g", (double)z[i]);
    fprintf(out, "\n");
  }
  fclose(in);
  fclose(out);
  return 0;
}
)C";

index::ExplicitSolution built(const std::string& config) {
  auto c = partition::load_problem_config(std::string(FLATMPC_DATA_DIR) + "/" + config);
  EXPECT_TRUE(c.ok()) << c.error().message;
  partition::ExplorerOptions o;
  o.threads = 2;
  auto b = partition::build_partition(c.value().general, o);
  EXPECT_TRUE(b.ok() && b.value().certificate.certified());
  auto s = index::ExplicitSolution::from_data(std::move(b).value().data);
  EXPECT_TRUE(s.ok()) << s.error().message;
  return std::move(s).value();
}

index::ExplicitSolution random_problem() {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 5, p = 4, m = 30;
  index::GeneralProblem g;
  g.kind = index::ProblemKind::kMpqp;
  index::MpqpProblem& q = g.mpqp;
  const Eigen::MatrixXd L = Eigen::MatrixXd::NullaryExpr(n, n, [&] { return u(rng); });
  q.H = L * L.transpose() + 0.5 * Eigen::MatrixXd::Identity(n, n);
  q.f = Eigen::VectorXd::NullaryExpr(n, [&] { return u(rng); });
  q.F = Eigen::MatrixXd::NullaryExpr(n, p, [&] { return u(rng); });
  q.A = Eigen::MatrixXd::NullaryExpr(m, n, [&] { return u(rng); });
  q.b = Eigen::VectorXd::NullaryExpr(m, [&] { return 0.5 * (u(rng) + 1.0); });
  q.B = -q.A * Eigen::MatrixXd::NullaryExpr(n, p, [&] { return u(rng); });
  q.thmin = Eigen::VectorXd::Constant(p, -1.0);
  q.thmax = Eigen::VectorXd::Constant(p, 1.0);
  q.Ath.resize(0, p);
  q.outputs = 2;
  partition::ExplorerOptions o;
  o.threads = 2;
  auto b = partition::build_partition(g, o);
  EXPECT_TRUE(b.ok() && b.value().certificate.certified());
  auto s = index::ExplicitSolution::from_data(std::move(b).value().data);
  EXPECT_TRUE(s.ok()) << s.error().message;
  return std::move(s).value();
}

struct Answer {
  int status = -1;
  std::vector<double> z;
};

// The export of s in precision, compiled and run on thetas.
std::vector<Answer> run_export(const index::ExplicitSolution& s, codegen::Precision precision,
                               const std::vector<index::ParamVector>& thetas) {
  const std::string dir = ::testing::TempDir() + "/c_solve_" + std::to_string(::getpid()) + "_" +
                          (precision == codegen::Precision::kFloat ? "f" : "d");
  auto code = codegen::export_solution_c(s, precision, "test.fmpc");
  EXPECT_TRUE(code) << code.error().message;
  if (!code) return {};
  EXPECT_TRUE(codegen::write_c_export(code.value(), dir));
  {
    std::ofstream q(dir + "/queries.txt");
    q.precision(17);
    for (const auto& t : thetas) {
      for (Eigen::Index i = 0; i < t.size(); ++i) q << t(i) << ' ';
      q << '\n';
    }
  }
  std::vector<Answer> out;
  for (const std::string& line : testing::run_c_driver(dir, kDriver, "-O1")) {
    std::istringstream ls(line);
    Answer r;
    ls >> r.status;
    double v;
    while (ls >> v) r.z.push_back(v);
    out.push_back(r);
  }
  std::filesystem::remove_all(dir);
  return out;
}

// Every region's centre, uniform parameters of the box, and non-finite ones.
std::vector<index::ParamVector> parameters(const index::ExplicitSolution& s) {
  std::vector<index::ParamVector> out;
  for (const auto& r : s.regions()) {
    const auto ball = partition::chebyshev_ball(r.H, r.h, 0.5 * (r.lower + r.upper), 1e6);
    if (ball.ok) out.push_back(ball.center);
  }
  Eigen::VectorXd lo, hi;
  s.mpqp().domain.axis_bounds(&lo, &hi);
  std::mt19937_64 rng(5);
  for (int k = 0; k < 2000; ++k) {
    index::ParamVector t(s.num_parameters());
    for (Eigen::Index d = 0; d < t.size(); ++d)
      t(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
    out.push_back(t);
  }
  index::ParamVector bad = out.front();
  bad(0) = NAN;
  out.push_back(bad);
  bad(0) = INFINITY;
  out.push_back(bad);
  return out;
}

void expect_export_matches(const index::ExplicitSolution& s) {
  const std::vector<index::ParamVector> thetas = parameters(s);
  for (const auto precision : {codegen::Precision::kDouble, codegen::Precision::kFloat}) {
    const bool single = precision == codegen::Precision::kFloat;
    SCOPED_TRACE(single ? "float" : "double");
    const std::vector<Answer> got = run_export(s, precision, thetas);
    ASSERT_EQ(got.size(), thetas.size());
    int changed = 0;
    double worst = 0.0;
    for (std::size_t i = 0; i < thetas.size(); ++i) {
      index::SolutionAnswer want;
      const index::EvalStatus st = s.solve(thetas[i], &want);
      const int want_status = st == index::EvalStatus::kOk             ? 0
                              : st == index::EvalStatus::kInvalidInput ? 2
                                                                       : 1;
      ASSERT_EQ(got[i].z.size(), static_cast<std::size_t>(s.num_outputs()));
      if (got[i].status != 0) {
        for (double v : got[i].z) EXPECT_EQ(v, -7.0) << "out written on status " << got[i].status;
      }
      if (want_status == 2) {
        EXPECT_EQ(got[i].status, 2);
        continue;
      }
      if (got[i].status != want_status) {
        ++changed;
        continue;
      }
      if (want_status != 0) continue;
      const double scale = std::max(1.0, want.z.cwiseAbs().maxCoeff());
      for (int j = 0; j < s.num_outputs(); ++j)
        worst = std::max(worst, std::abs(got[i].z[j] - want.z(j)) / scale);
    }
    if (single) {
      EXPECT_LE(changed, static_cast<int>(0.002 * thetas.size())) << changed << " changed";
      EXPECT_LE(worst, 1e-3);
    } else {
      EXPECT_EQ(changed, 0);
      EXPECT_LE(worst, 1e-9);
    }
  }
}

TEST(CSolveExport, PeersProblemsInBothPrecisions) {
  for (const char* config : {"mpt3_scalar.json", "pdaqp_facet_to_facet.json", "ppopt_factory.json",
                             "double_integrator.json"}) {
    SCOPED_TRACE(config);
    expect_export_matches(built(config));
  }
}

TEST(CSolveExport, ARandomFourParameterMpqpInBothPrecisions) {
  const index::ExplicitSolution s = random_problem();
  EXPECT_GT(s.num_regions(), 50);
  expect_export_matches(s);
  auto code = codegen::export_solution_c(s, codegen::Precision::kFloat, "test.fmpc");
  ASSERT_TRUE(code);
  // The bound by construction: the walk's regions, then every region.
  long long rows = 0;
  for (const auto& r : s.regions()) rows += r.H.rows();
  EXPECT_GE(code.value().worst_case.half_spaces, rows);
  EXPECT_NE(code.value().header.find(std::to_string(code.value().worst_case.half_spaces)),
            std::string::npos);
}

}  // namespace
}  // namespace flatmpc
