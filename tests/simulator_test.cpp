// The closed-loop simulator: model (1) with u = phi_psi(v) is the linear
// model x+ = A x + B v (to 1e-9), and the paper's explicit controller flies
// x0 = (1.2, -1.0, 0.8, 0, 0, 0) to within 0.05 of hover in 400 steps with
// inputs inside U, whether psi is constant or rotating.
#include "flatmpc/client/simulator.hpp"

#include <gtest/gtest.h>

#include <random>

#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/flatness.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

TEST(Simulator, NonlinearModelWithPhiIsTheLinearModel) {
  const index::Model& m = testing::paper_problem().model;
  const auto A = index::state_matrix(m);
  const auto B = index::input_matrix(m);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> v(-3.0, 3.0), psi(-3.14, 3.14);
  for (int i = 0; i < 5000; ++i) {
    const StateVector x = testing::random_state_in_box(rng);
    index::InputVector in(v(rng), v(rng), v(rng));
    const double p = psi(rng);
    const StateVector got = client::step_model(m, x, index::phi_psi(in, p, m.g), p);
    ASSERT_LE((got - (A * x + B * in)).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Simulator, ThePapersControllerSettlesWithInputsInU) {
  const index::Problem& p = testing::paper_problem();
  const std::string store = testing::store_with_horizon(p.mpc.Np);
  auto walk = Controller::open(store, "walk");
  ASSERT_TRUE(walk);
  client::ControlSource source = [&](const StateVector& x, double psi, int hint, double*) {
    Control c;
    if (walk.value().evaluate(x, psi, &c, LookupMode::kNearest, hint) != EvalStatus::kOk)
      return index::Result<Control>(index::make_error(index::ErrorCode::kUnsupported, "none"));
    return index::Result<Control>(c);
  };
  for (double yaw_rate : {0.0, 0.5}) {
    client::SimOptions o;
    o.x0 << 1.2, -1.0, 0.8, 0, 0, 0;
    o.yaw_rate = yaw_rate;
    std::vector<client::SimStep> steps;
    ASSERT_TRUE(client::simulate(p.model, o, source, &steps));
    ASSERT_EQ(steps.size(), 400u);
    for (const auto& s : steps) {
      ASSERT_TRUE(s.answered) << s.step;
      ASSERT_TRUE(index::in_input_set(s.control.u, p.model, 1e-9)) << s.step;
    }
    EXPECT_LE(steps.back().x.cwiseAbs().maxCoeff(), 0.05) << "yaw rate " << yaw_rate;
  }
}

}  // namespace
}  // namespace flatmpc
