// The condensed mpQP against a rollout of the dynamics: at random (x, z) the
// objective equals the MPC cost of the rolled-out plan, and each row of
// G z - w - S x equals the matching constraint value of the rollout.
#include "flatmpc/index/mpqp.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "test_support.hpp"

namespace flatmpc {
namespace {

constexpr double kRelTol = 1e-11;

struct Rollout {
  double cost = 0.0;
  std::vector<index::StateVector> x;  // x_0..x_Np
};

Rollout roll_out(const index::Problem& p, const index::StateVector& x0, const Eigen::VectorXd& z) {
  const auto A = index::state_matrix(p.model);
  const auto B = index::input_matrix(p.model);
  Rollout r;
  r.x.push_back(x0);
  for (int k = 0; k < p.mpc.Np; ++k) {
    const index::InputVector v = z.segment<3>(3 * k);
    r.cost += r.x[k].dot(p.mpc.Q * r.x[k]) + v.dot(p.mpc.R * v);
    r.x.push_back(A * r.x[k] + B * v);
  }
  r.cost += r.x.back().dot(p.mpc.P * r.x.back());
  return r;
}

void expect_matches_rollout(const index::Problem& p, int seed) {
  const index::CondensedMpqp q = index::condense(p);
  ASSERT_EQ(q.num_decisions(), 3 * p.mpc.Np);
  ASSERT_EQ(q.num_parameters(), 6);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, 2);
  for (int t = 0; t < 500; ++t) {
    const index::StateVector x = testing::random_state_in_box(rng, 1.3);
    Eigen::VectorXd z(q.num_decisions());
    for (Eigen::Index i = 0; i < z.size(); ++i) z(i) = n(rng);
    const Rollout r = roll_out(p, x, z);
    EXPECT_NEAR(q.cost(x, z), r.cost, kRelTol * std::max(1.0, r.cost));
    const Eigen::VectorXd g = q.G * z - q.w - q.S * x;
    for (int i = 0; i < q.num_constraints(); ++i) {
      const index::RowOrigin& o = q.origin[i];
      double expected = 0.0;
      switch (o.kind) {
        case index::RowKind::kInput:
          expected = p.sv.facets.H.row(o.row).dot(z.segment<3>(3 * o.step)) - p.sv.facets.h(o.row);
          break;
        case index::RowKind::kState:
          expected = p.mpc.X.H.row(o.row).dot(r.x[o.step]) - p.mpc.X.h(o.row);
          break;
        case index::RowKind::kTerminal:
          expected = p.mpc.terminal_set.H.row(o.row).dot(r.x[o.step]) - p.mpc.terminal_set.h(o.row);
          break;
      }
      ASSERT_NEAR(g(i), expected, kRelTol * std::max(1.0, std::abs(expected))) << "row " << i;
    }
  }
}

TEST(Condense, PaperProblemHasNineVariablesAndSixtyRows) {
  const index::CondensedMpqp q = index::condense(testing::paper_problem());
  EXPECT_EQ(q.num_decisions(), 9);
  EXPECT_EQ(q.num_constraints(), 60);
  int inputs = 0, states = 0;
  for (const auto& o : q.origin) {
    inputs += o.kind == index::RowKind::kInput;
    states += o.kind == index::RowKind::kState;
    if (o.kind == index::RowKind::kState) {
      EXPECT_GE(o.step, 1);  // x_0 is the parameter, constrained by the domain only
      EXPECT_LE(o.step, 3);
    }
  }
  EXPECT_EQ(inputs, 24);
  EXPECT_EQ(states, 36);
  Eigen::LLT<Eigen::MatrixXd> llt(q.H);
  EXPECT_EQ(llt.info(), Eigen::Success);
}

TEST(Condense, MatchesRolloutOnThePaperProblem) {
  expect_matches_rollout(testing::paper_problem(), 1);
}

TEST(Condense, MatchesRolloutWithTerminalCostAndSetAndLongerHorizon) {
  index::Problem p = testing::paper_problem();
  p.mpc.Np = 5;
  p.mpc.P = Eigen::MatrixXd::Identity(6, 6) * 30.0;
  Eigen::VectorXd lo(6), hi(6);
  lo << -1, -1, -1, -0.5, -0.5, -0.5;
  hi = -lo;
  p.mpc.terminal_set = index::box_polytope(lo, hi);
  const index::CondensedMpqp q = index::condense(p);
  EXPECT_EQ(q.num_constraints(), 5 * 8 + 5 * 12 + 12);
  expect_matches_rollout(p, 2);
}

TEST(Condense, InputRowsOnlyKeepsTheSvRows) {
  const index::CondensedMpqp q = index::condense(testing::paper_problem());
  const index::CondensedMpqp r = index::input_rows_only(q);
  EXPECT_EQ(r.num_constraints(), 24);
  EXPECT_TRUE(r.S.isZero());
  for (const auto& o : r.origin) EXPECT_EQ(o.kind, index::RowKind::kInput);
}

}  // namespace
}  // namespace flatmpc
