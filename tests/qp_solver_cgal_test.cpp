// The dense QP solver and the online MPC against CGAL's exact QP solver: same
// outcome (optimal or infeasible) and the same minimiser.
#include <gtest/gtest.h>

#include <random>

#include "cgal_qp_oracle.hpp"
#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

constexpr double kAgreeTol = 1e-8;

TEST(DenseQpSolverVsCgal, SmallRandomInstances) {
  std::mt19937_64 rng(77);
  std::normal_distribution<double> nd(0, 1);
  std::uniform_int_distribution<int> dim(1, 4), rows(1, 8);
  int infeasible = 0, optimal = 0;
  for (int t = 0; t < 150; ++t) {
    const int n = dim(rng), m = rows(rng);
    Eigen::MatrixXd A(n, n), G(m, n);
    Eigen::VectorXd f(n), b(m);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) A(i, j) = nd(rng);
      f(i) = 3 * nd(rng);
    }
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) G(i, j) = nd(rng);
      b(i) = nd(rng);  // sometimes infeasible
    }
    const Eigen::MatrixXd H = A.transpose() * A + 0.5 * Eigen::MatrixXd::Identity(n, n);
    auto s = index::DenseQpSolver::create(H, G);
    ASSERT_TRUE(s.ok());
    const index::QpOutcome outcome = s.value().solve(f, b);
    const testing::ExactQpAnswer exact = testing::solve_exactly(H, f, G, b);
    ASSERT_TRUE(exact.optimal || exact.infeasible);
    if (exact.infeasible) {
      EXPECT_EQ(outcome, index::QpOutcome::kInfeasible) << "trial " << t;
      ++infeasible;
    } else {
      ASSERT_EQ(outcome, index::QpOutcome::kOptimal) << "trial " << t;
      EXPECT_LE((s.value().z() - exact.z).cwiseAbs().maxCoeff(), kAgreeTol)
          << "trial " << t << "\nexpected " << exact.z.transpose() << "\nactual   "
          << s.value().z().transpose();
      ++optimal;
    }
  }
  EXPECT_GT(infeasible, 5);
  EXPECT_GT(optimal, 50);
}

TEST(OnlineMpcVsCgal, PaperProblemAtRandomStates) {
  const index::Problem& p = testing::paper_problem();
  auto mpc = index::OnlineMpc::create(p);
  ASSERT_TRUE(mpc.ok()) << mpc.error().message;
  const index::CondensedMpqp& q = mpc.value().mpqp();
  std::mt19937_64 rng(78);
  int feasible = 0, infeasible = 0;
  std::uniform_real_distribution<double> edge(1.3, 1.5);
  for (int t = 0; t < 120; ++t) {
    index::StateVector x = testing::random_state_in_box(rng);
    if (t % 2 == 1) {  // near a face of X and moving out: often infeasible
      const int axis = t % 3;
      x(axis) = edge(rng);
      x(3 + axis) = 0.5 + 0.5 * x(3 + axis) * x(3 + axis);
    }
    index::Control c;
    const index::EvalStatus st = mpc.value().evaluate(x, 0.0, index::LookupMode::kStrict, &c);
    const Eigen::VectorXd f = q.F * x, b = q.w + q.S * x;
    const testing::ExactQpAnswer exact = testing::solve_exactly(q.H, f, q.G, b);
    if (exact.infeasible) {
      EXPECT_EQ(st, index::EvalStatus::kOutsideFeasibleSet) << "x = " << x.transpose();
      ++infeasible;
    } else {
      ASSERT_TRUE(exact.optimal);
      ASSERT_EQ(st, index::EvalStatus::kOk) << "x = " << x.transpose();
      EXPECT_LE((c.sequence - exact.z).cwiseAbs().maxCoeff(), 1e-7) << "x = " << x.transpose();
      ++feasible;
    }
  }
  EXPECT_GT(feasible, 10);
  EXPECT_GT(infeasible, 10);
}

}  // namespace
}  // namespace flatmpc
