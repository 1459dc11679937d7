// The problem kinds of SPEC section 13 through the certified builder, the
// store and ExplicitSolution, held against the peers' own test problems (the
// region counts their test suites assert: MPT3, ParametricDAQP.jl, PPOPT)
// and against the online QP at sampled parameters, on a double integrator
// and on random mpQPs.
#include <gtest/gtest.h>

#include <random>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/index/mpqp_problem.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/store.hpp"
#include "flatmpc/partition/builder.hpp"

namespace flatmpc {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// The problem built (coverage certified), written, read back and loaded.
index::ExplicitSolution build_or_die(const index::GeneralProblem& p) {
  partition::ExplorerOptions o;
  o.threads = 2;
  auto built = partition::build_partition(p, o);
  EXPECT_TRUE(built.ok()) << built.error().message;
  const partition::BuildResult& b = built.value();
  EXPECT_TRUE(b.certificate.certified()) << partition::describe_holes(b.certificate);
  EXPECT_EQ(b.stats.lp_failures, 0);
  index::StoreFileInfo info;
  auto decoded = index::decode_store(index::encode_store(b.data), &info);
  EXPECT_TRUE(decoded.ok()) << decoded.error().message;
  EXPECT_EQ(info.version, index::kGeneralStoreFormatVersion);
  EXPECT_EQ(decoded.value().regions.size(), b.data.regions.size());
  auto solution = index::ExplicitSolution::from_data(std::move(decoded).value(), info);
  EXPECT_TRUE(solution.ok()) << solution.error().message;
  return std::move(solution).value();
}

index::GeneralProblem kind_of(const index::MpqpProblem& p) {
  index::GeneralProblem g;
  g.kind = index::ProblemKind::kMpqp;
  g.mpqp = p;
  return g;
}

index::GeneralProblem kind_of(const index::LtiProblem& p) {
  index::GeneralProblem g;
  g.kind = index::ProblemKind::kLti;
  g.lti = p;
  return g;
}

// Every sampled parameter of the domain: when the QP is feasible there, some
// region holds it, its plan is the QP's and ExplicitSolution::solve() gives
// that plan's outputs and the optimal value; regions never overlap; and no
// region holds an infeasible parameter. Returns the feasible samples.
int expect_partition_matches_qp(const index::ExplicitSolution& solution, int samples,
                                unsigned seed = 3) {
  const index::CondensedMpqp& q = solution.mpqp();
  const index::MpqpMaps& maps = solution.maps();
  const auto regions = solution.regions();
  auto qp = index::DenseQpSolver::create(q.H, q.G).value();
  std::vector<index::ActiveSetLaw> laws;
  for (const auto& r : regions) laws.push_back(maps.law(r.active).value());
  VectorXd lo, hi;
  q.domain.axis_bounds(&lo, &hi);
  std::mt19937_64 rng(seed);
  int feasible_count = 0;
  for (int s = 0; s < samples; ++s) {
    VectorXd x(q.num_parameters());
    for (int d = 0; d < x.size(); ++d)
      x(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
    if (q.domain.max_violation(x) > 0) continue;
    const bool feasible = qp.solve(q.linear_term(x), q.w + q.S * x) == index::QpOutcome::kOptimal;
    feasible_count += feasible;
    int inside = 0, strictly = 0;
    for (std::size_t i = 0; i < regions.size(); ++i) {
      double viol = -INFINITY;
      for (int id : regions[i].facets) {
        viol = std::max(viol, laws[i].rows.row(id).dot(x) - laws[i].rhs(id));
      }
      if (viol > 1e-7) continue;
      ++inside;
      strictly += viol < -1e-7;
      if (!feasible) continue;
      const VectorXd z = laws[i].Fz * x + laws[i].fz;
      const double scale = std::max(1.0, qp.z().cwiseAbs().maxCoeff());
      if ((z - qp.z()).cwiseAbs().maxCoeff() > 1e-7 * scale) {
        ADD_FAILURE() << "region " << i << " plan off the QP's by "
                      << (z - qp.z()).cwiseAbs().maxCoeff() << " at x = " << x.transpose();
        return feasible_count;
      }
      const double cost = x.dot(laws[i].gamma * x) + laws[i].alpha.dot(x) + laws[i].beta;
      EXPECT_NEAR(cost, q.cost(x, qp.z()), 1e-7 * std::max(1.0, std::abs(cost)));
    }
    EXPECT_LE(strictly, 1) << "overlap at x = " << x.transpose();
    index::SolutionAnswer answer;
    const index::EvalStatus status = solution.solve(x, &answer);
    if (feasible) {
      EXPECT_GE(inside, 1) << "hole at x = " << x.transpose();
      EXPECT_EQ(status, index::EvalStatus::kOk) << "x = " << x.transpose();
      if (status != index::EvalStatus::kOk) continue;
      const VectorXd z = qp.z().head(solution.num_outputs());
      EXPECT_LE((answer.z - z).cwiseAbs().maxCoeff(),
                1e-7 * std::max(1.0, z.cwiseAbs().maxCoeff()));
      const double cost = q.cost(x, qp.z());
      EXPECT_NEAR(answer.cost, cost, 1e-7 * std::max(1.0, std::abs(cost)));
    } else {
      EXPECT_EQ(strictly, 0) << "a region holds the infeasible x = " << x.transpose();
    }
  }
  return feasible_count;
}

MatrixXd mat(int rows, int cols, std::initializer_list<double> v) {
  MatrixXd M(rows, cols);
  auto it = v.begin();
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) M(i, j) = *it++;
  return M;
}

VectorXd vec(std::initializer_list<double> v) {
  VectorXd out(static_cast<Eigen::Index>(v.size()));
  int i = 0;
  for (double d : v) out(i++) = d;
  return out;
}

// MPT3's test_empccontroller_12_pass: x+ = 1.4 x + u, N = 2, |x| <= 5,
// |u| <= 1, Q = R = 1. MPT3 asserts 5 regions and the feasible set
// [-3.77551020408163, 3.77551020408163].
index::LtiProblem mpt3_scalar() {
  index::LtiProblem p;
  p.A = mat(1, 1, {1.4});
  p.B = mat(1, 1, {1.0});
  p.Q = mat(1, 1, {1.0});
  p.R = mat(1, 1, {1.0});
  p.N = 2;
  p.xmin = vec({-5});
  p.xmax = vec({5});
  p.umin = vec({-1});
  p.umax = vec({1});
  p.terminal_H.resize(0, 1);
  return p;
}

TEST(ProblemKinds, Mpt3ScalarLtiHasFiveRegionsOverItsFeasibleSet) {
  const index::ExplicitSolution s = build_or_die(kind_of(mpt3_scalar()));
  EXPECT_EQ(s.num_regions(), 5);
  // The feasible set's ends: the outermost regions' rows (the stored boxes
  // are rounded outward to 16 bits of the parameter box).
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& r : s.regions()) {
    for (Eigen::Index i = 0; i < r.H.rows(); ++i) {
      if (r.H(i, 0) > 0) hi = std::max(hi, r.h(i) / r.H(i, 0));
      if (r.H(i, 0) < 0) lo = std::min(lo, r.h(i) / r.H(i, 0));
    }
  }
  EXPECT_NEAR(lo, -3.77551020408163, 1e-12);
  EXPECT_NEAR(hi, 3.77551020408163, 1e-12);
  EXPECT_GT(expect_partition_matches_qp(s, 2000), 1000);
  index::SolutionAnswer a;
  EXPECT_EQ(s.solve(index::ParamVector::Constant(1, 3.8), &a),
            index::EvalStatus::kOutsideFeasibleSet);
  EXPECT_EQ(s.solve(index::ParamVector::Constant(1, NAN), &a), index::EvalStatus::kInvalidInput);
  EXPECT_EQ(s.solve(index::ParamVector::Zero(2), &a), index::EvalStatus::kInvalidInput);
}

// ParametricDAQP.jl's "Violated Facet-to-facet" problem: 12 full-dimensional
// regions (27 with the lower-dimensional ones, which flatmpc does not keep).
TEST(ProblemKinds, ParametricDaqpFacetToFacetHasTwelveRegions) {
  index::MpqpProblem p;
  p.H = MatrixXd::Identity(3, 3);
  p.f = VectorXd::Zero(3);
  p.F = MatrixXd::Zero(3, 2);
  p.A = mat(6, 3, {1, 0, -1, -1, 0, -1, 0, 1, -1, 0, -1, -1, 0.75, 0.64, -1, -0.75, -0.64, -1});
  p.b = VectorXd::Constant(6, -1.0);
  p.B = mat(6, 2, {1, 0, -1, 0, 0, -1, 0, 1, 1, 0, -1, 0});
  p.thmin = VectorXd::Constant(2, -1.5);
  p.thmax = VectorXd::Constant(2, 1.5);
  p.Ath.resize(0, 2);
  const index::ExplicitSolution s = build_or_die(kind_of(p));
  EXPECT_EQ(s.num_regions(), 12);
  EXPECT_GT(expect_partition_matches_qp(s, 4000), 1000);
}

// PPOPT's factory problem (a linear term f, no F): 4 regions.
TEST(ProblemKinds, PpoptFactoryProblemHasFourRegions) {
  index::MpqpProblem p;
  p.H = 2.0 * vec({153, 162, 162, 126}).asDiagonal();
  p.f = VectorXd::Constant(4, 25.0);
  p.F = MatrixXd::Zero(4, 2);
  p.A.resize(8, 4);
  p.A << 1, 1, 0, 0, 0, 0, 1, 1, -1, 0, -1, 0, 0, -1, 0, -1, -MatrixXd::Identity(4, 4);
  p.b = vec({350, 600, 0, 0, 0, 0, 0, 0});
  p.B = MatrixXd::Zero(8, 2);
  p.B(2, 0) = -1;
  p.B(3, 1) = -1;
  p.thmin = VectorXd::Zero(2);
  p.thmax = VectorXd::Constant(2, 1000.0);
  p.Ath.resize(0, 2);
  const index::ExplicitSolution s = build_or_die(kind_of(p));
  EXPECT_EQ(s.num_regions(), 4);
  EXPECT_GT(expect_partition_matches_qp(s, 4000), 500);
}

TEST(ProblemKinds, DoubleIntegratorOverEightStepsMatchesTheQp) {
  index::LtiProblem p;
  p.A = mat(2, 2, {1, 1, 0, 1});
  p.B = mat(2, 1, {1, 0.5});
  p.Q = MatrixXd::Identity(2, 2);
  p.R = mat(1, 1, {1.0});
  p.N = 8;
  p.xmin = VectorXd::Constant(2, -5.0);
  p.xmax = VectorXd::Constant(2, 5.0);
  p.umin = vec({-1});
  p.umax = vec({1});
  p.terminal_H.resize(0, 2);
  const index::ExplicitSolution s = build_or_die(kind_of(p));
  EXPECT_GT(s.num_regions(), 20);
  EXPECT_GT(expect_partition_matches_qp(s, 3000), 1000);
}

// Random mpQPs of 1-8 parameters, 1-8 variables and up to 70 rows, made as
// ParametricDAQP's tests make them: B = -A F0, b >= 0, so z = -F0 th is
// feasible at every th (up to 6,907 regions here).
TEST(ProblemKinds, RandomMpqpsMatchTheQp) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 12; ++trial) {
    const int np = 1 + trial % 8, n = 1 + (trial * 5) % 8;
    const int m = std::min(70, 2 * n + 3 + trial * 5);
    index::MpqpProblem p;
    const MatrixXd L = MatrixXd::NullaryExpr(n, n, [&] { return u(rng); });
    p.H = L * L.transpose() + 0.5 * MatrixXd::Identity(n, n);
    p.f = VectorXd::NullaryExpr(n, [&] { return u(rng); });
    p.F = MatrixXd::NullaryExpr(n, np, [&] { return u(rng); });
    p.A = MatrixXd::NullaryExpr(m, n, [&] { return u(rng); });
    p.b = VectorXd::NullaryExpr(m, [&] { return 0.5 * (u(rng) + 1.0); });
    p.B = -p.A * MatrixXd::NullaryExpr(n, np, [&] { return u(rng); });
    p.thmin = VectorXd::Constant(np, -1.0);
    p.thmax = VectorXd::Constant(np, 1.0);
    p.Ath.resize(0, np);
    SCOPED_TRACE("trial " + std::to_string(trial) + ": " + std::to_string(np) + " parameters, " +
                 std::to_string(n) + " variables, " + std::to_string(m) + " rows");
    const index::ExplicitSolution s = build_or_die(kind_of(p));
    EXPECT_GE(s.num_regions(), 1);
    EXPECT_GT(expect_partition_matches_qp(s, 600, 100 + trial), 0);
  }
}

TEST(ProblemKinds, BadProblemsAreRefusedNamingTheField) {
  index::MpqpProblem p;
  p.H = mat(2, 2, {1, 0, 0, -1});
  p.f = VectorXd::Zero(2);
  p.F = MatrixXd::Zero(2, 1);
  p.A = MatrixXd::Identity(2, 2);
  p.b = VectorXd::Ones(2);
  p.B = MatrixXd::Zero(2, 1);
  p.thmin = vec({-1});
  p.thmax = vec({1});
  p.Ath.resize(0, 1);
  auto message = [](const index::Status& s) {
    return s.ok() ? std::string("ok") : s.error().message;
  };
  EXPECT_EQ(message(index::check(p)), "mpqp.H: must be positive definite");
  p.H = mat(2, 2, {1, 0.5, 0, 1});
  EXPECT_EQ(message(index::check(p)), "mpqp.H: must be symmetric");
  p.H = MatrixXd::Identity(2, 2);
  EXPECT_EQ(message(index::check(p)), "ok");
  p.thmax = vec({-1});
  EXPECT_EQ(message(index::check(p)),
            "mpqp.thmin: entry 0 must be below mpqp.thmax's (the box is empty)");
  p.thmax = vec({1});
  p.B = MatrixXd::Zero(3, 1);
  EXPECT_EQ(message(index::check(p)), "mpqp.B: must be 2 x 1, is 3 x 1");
  p.B = MatrixXd::Zero(2, 1);
  p.f(1) = NAN;
  EXPECT_EQ(message(index::check(p)), "mpqp.f: must hold finite numbers");
  p.f(1) = 0;
  p.thmin = VectorXd::Constant(17, -1);
  EXPECT_EQ(message(index::check(p)),
            "mpqp.thmin (parameters): 17 is beyond flatmpc's limit of 16");
  index::LtiProblem lti = mpt3_scalar();
  lti.N = 65;
  EXPECT_EQ(message(index::check(lti)),
            "lti.N: 65 steps of 1 inputs are beyond flatmpc's limit of 64 variables");
  lti.N = 2;
  lti.R = mat(1, 1, {0.0});
  EXPECT_EQ(message(index::check(lti)), "lti.R: must be positive definite");
}

}  // namespace
}  // namespace flatmpc
