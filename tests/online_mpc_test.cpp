// The online MPC: at random states of X its plan satisfies the KKT conditions
// of the condensed QP, the reported control is consistent (v = z_0,
// u = phi_psi(v) in U, cost = J(x, z)), states outside X are outside, and
// nearest mode falls back to an input-feasible law.
#include "flatmpc/index/online_mpc.hpp"

#include <gtest/gtest.h>

#include <random>

#include "qp_oracles.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

TEST(OnlineMpc, PlansSatisfyKktAndControlsAreConsistent) {
  const index::Problem& p = testing::paper_problem();
  auto created = index::OnlineMpc::create(p);
  ASSERT_TRUE(created.ok()) << created.error().message;
  index::OnlineMpc& mpc = created.value();
  const index::CondensedMpqp& q = mpc.mpqp();
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> yaw(-3.14, 3.14);
  int feasible = 0;
  for (int t = 0; t < 5000; ++t) {
    const index::StateVector x = testing::random_state_in_box(rng);
    index::Control c;
    const double psi = yaw(rng);
    const index::EvalStatus st = mpc.evaluate(x, psi, index::LookupMode::kStrict, &c);
    ASSERT_NE(st, index::EvalStatus::kFailed) << x.transpose();
    if (st != index::EvalStatus::kOk) continue;
    ++feasible;
    const Eigen::VectorXd f = q.F * x, b = q.w + q.S * x;
    const testing::KktResiduals r =
        testing::kkt_residuals(q.H, f, q.G, b, c.sequence, mpc.solver().lambda());
    ASSERT_LE(r.worst(), 1e-9) << "x = " << x.transpose() << " stationarity " << r.stationarity
                               << " primal " << r.primal << " dual " << r.dual;
    EXPECT_EQ(c.region, -1);
    EXPECT_FALSE(c.fallback);
    EXPECT_EQ(c.v, c.sequence.head<3>());
    EXPECT_NEAR(c.cost, q.cost(x, c.sequence), 1e-9 * std::max(1.0, c.cost));
    EXPECT_GE(c.cost, 0.0);
    EXPECT_TRUE(index::in_input_set(c.u, p.model, 1e-9));
    const index::Attitude u = index::phi_psi(c.v, psi, p.model.g);
    EXPECT_NEAR(u.thrust, c.u.thrust, 1e-12);  // applied_input clamps round-off into U
    EXPECT_EQ(index::applied_input(c.v, psi, p.model).thrust, c.u.thrust);
  }
  EXPECT_GT(feasible, 200);
}

TEST(OnlineMpc, OriginIsHover) {
  auto mpc = index::OnlineMpc::create(testing::paper_problem());
  index::Control c;
  ASSERT_EQ(mpc.value().evaluate(index::StateVector::Zero(), 0.0, index::LookupMode::kStrict, &c),
            index::EvalStatus::kOk);
  EXPECT_LE(c.sequence.cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_NEAR(c.u.thrust, 9.81, 1e-12);
  EXPECT_EQ(c.cost, 0.0);
}

TEST(OnlineMpc, OutsideTheDomainAndNearestMode) {
  const index::Problem& p = testing::paper_problem();
  auto mpc = index::OnlineMpc::create(p);
  index::StateVector x;
  x << 1.5 + 1e-3, 0, 0, 0, 0, 0;
  index::Control c;
  EXPECT_EQ(mpc.value().evaluate(x, 0.0, index::LookupMode::kStrict, &c),
            index::EvalStatus::kOutsideFeasibleSet);
  // Within the boundary tolerance the state still counts as inside X.
  x(0) = 1.5 + 0.5 * index::kBoundaryTolerance;
  x(3) = -0.5;
  EXPECT_EQ(mpc.value().evaluate(x, 0.0, index::LookupMode::kStrict, &c), index::EvalStatus::kOk);
  // Far outside: nearest answers with an input-feasible plan, flagged.
  x << 5, -4, 2, 3, 3, -3;
  ASSERT_EQ(mpc.value().evaluate(x, 0.4, index::LookupMode::kNearest, &c), index::EvalStatus::kOk);
  EXPECT_TRUE(c.fallback);
  for (int k = 0; k < p.mpc.Np; ++k) {
    EXPECT_LE(p.sv.facets.max_violation(c.sequence.segment<3>(3 * k)), 1e-9);
  }
  EXPECT_TRUE(index::in_input_set(c.u, p.model, 1e-9));
}

TEST(OnlineMpc, WarmStartGivesTheSameAnswer) {
  auto mpc = index::OnlineMpc::create(testing::paper_problem());
  std::mt19937_64 rng(22);
  int compared = 0;
  for (int t = 0; t < 2000; ++t) {
    const index::StateVector x = testing::random_state_in_box(rng);
    index::Control cold, warm;
    if (mpc.value().evaluate(x, 0, index::LookupMode::kStrict, &cold) != index::EvalStatus::kOk)
      continue;
    const std::vector<int> active = mpc.value().solver().active_set();
    const index::StateVector x2 = x + 1e-3 * testing::random_state_in_box(rng);
    index::Control again;
    const index::EvalStatus s2 = mpc.value().evaluate(x2, 0, index::LookupMode::kStrict, &again);
    const index::EvalStatus s3 =
        mpc.value().evaluate(x2, 0, index::LookupMode::kStrict, &warm, active);
    ASSERT_EQ(s2, s3);
    if (s2 != index::EvalStatus::kOk) continue;
    EXPECT_LE((again.sequence - warm.sequence).cwiseAbs().maxCoeff(), 1e-9);
    ++compared;
  }
  EXPECT_GT(compared, 100);
}

}  // namespace
}  // namespace flatmpc
