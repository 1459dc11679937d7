// Oracles: h_psi(phi_psi(v)) = v (the flatness identity), phi_psi maps S_v
// into U for every yaw, and the closed form of V* agrees with a brute-force
// sweep over the yaw angle.
#include "flatmpc/index/flatness.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "test_support.hpp"

namespace flatmpc {
namespace {

constexpr double kIdentityTol = 1e-12;
constexpr double kInputSetTol = 1e-12;

TEST(Flatness, HOfPhiIsIdentity) {
  std::mt19937_64 rng(7);
  const double g = 9.81;
  std::uniform_real_distribution<double> horiz(-8.0, 8.0), vert(-g + 1e-3, 10.0),
      yaw(-2 * std::numbers::pi, 2 * std::numbers::pi);
  for (int i = 0; i < 5000; ++i) {
    index::InputVector v(horiz(rng), horiz(rng), vert(rng));
    const double psi = yaw(rng);
    const index::InputVector back = index::h_psi(index::phi_psi(v, psi, g), psi, g);
    const double scale = std::max(1.0, v.cwiseAbs().maxCoeff());
    ASSERT_LE((back - v).cwiseAbs().maxCoeff(), kIdentityTol * scale)
        << "v = " << v.transpose() << " psi = " << psi << " back = " << back.transpose();
  }
}

TEST(Flatness, HoverNeedsThrustGAndLevelAttitude) {
  const index::Attitude u = index::phi_psi(index::InputVector::Zero(), 0.7, 9.81);
  EXPECT_NEAR(u.thrust, 9.81, 1e-15);
  EXPECT_EQ(u.roll, 0.0);
  EXPECT_EQ(u.pitch, 0.0);
}

TEST(Flatness, PhiMapsSvIntoUForEveryYaw) {
  const index::Problem& p = testing::paper_problem();
  const auto& V = p.sv.vertices;
  ASSERT_GT(V.rows(), 0);
  std::mt19937_64 rng(11);
  std::exponential_distribution<double> expo(1.0);
  std::uniform_real_distribution<double> yaw(-std::numbers::pi, std::numbers::pi);
  int tested = 0;
  for (int i = 0; i < 20000; ++i) {
    // Random convex combination of the vertices (Dirichlet(1,...,1)).
    Eigen::VectorXd wts(V.rows());
    for (Eigen::Index k = 0; k < wts.size(); ++k) wts(k) = expo(rng);
    wts /= wts.sum();
    const index::InputVector v = V.transpose() * wts;
    if (v(2) + p.model.g < 1e-6) continue;  // the apex: thrust 0, attitude undefined
    ASSERT_LE(p.sv.facets.max_violation(v), 1e-12);
    const index::Attitude u = index::phi_psi(v, yaw(rng), p.model.g);
    ASSERT_TRUE(index::in_input_set(u, p.model, kInputSetTol))
        << "v = " << v.transpose() << " T = " << u.thrust << " roll = " << u.roll
        << " pitch = " << u.pitch;
    ++tested;
  }
  EXPECT_GT(tested, 19000);
}

// Laws put v on the apex of S_v up to round-off, where phi_psi's angles are
// meaningless (0.6 rad was seen for a thrust of 1e-12 m/s^2): the applied
// input stays in U, reproduces v to within the thrust, and equals phi_psi
// away from the apex.
TEST(Flatness, AppliedInputStaysInUAtTheApex) {
  const index::Problem& p = testing::paper_problem();
  const index::InputVector apex(0.0, 0.0, -p.model.g);
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> dir(-1.0, 1.0), yaw(-std::numbers::pi, std::numbers::pi);
  std::uniform_int_distribution<int> exponent(-14, -6);
  int wild = 0;
  for (int i = 0; i < 20000; ++i) {
    const double size = std::pow(10.0, exponent(rng));
    const index::InputVector v = apex + size * index::InputVector(dir(rng), dir(rng), dir(rng));
    const double psi = yaw(rng);
    const index::Attitude raw = index::phi_psi(v, psi, p.model.g);
    wild += !index::in_input_set(raw, p.model);
    const index::Attitude u = index::applied_input(v, psi, p.model);
    ASSERT_TRUE(index::in_input_set(u, p.model)) << v.transpose();
    ASSERT_LE((index::h_psi(u, psi, p.model.g) - v).norm(), 2.0 * (v - apex).norm() + 1e-15);
  }
  EXPECT_GT(wild, 1000);  // the raw map does leave U here: the clamp is needed
  // Inside S_v, away from the apex: nothing changes.
  for (int i = 0; i < 2000; ++i) {
    const index::InputVector v(0.3 * dir(rng), 0.3 * dir(rng), dir(rng));
    const double psi = yaw(rng);
    const index::Attitude a = index::phi_psi(v, psi, p.model.g);
    const index::Attitude b = index::applied_input(v, psi, p.model);
    ASSERT_EQ(a.thrust, b.thrust);
    ASSERT_EQ(a.roll, b.roll);
    ASSERT_EQ(a.pitch, b.pitch);
  }
}

TEST(Flatness, YawFreeSetMatchesSweepOverYaw) {
  const index::Problem& p = testing::paper_problem();
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> horiz(-3.0, 3.0), vert(-9.0, 6.0);
  int inside = 0, outside = 0;
  for (int i = 0; i < 3000; ++i) {
    const index::InputVector v(horiz(rng), horiz(rng), vert(rng));
    bool all_yaws = true;
    for (int k = 0; k < 720 && all_yaws; ++k) {
      const double psi = 2 * std::numbers::pi * k / 720;
      all_yaws = index::in_input_set(index::phi_psi(v, psi, p.model.g), p.model);
    }
    const bool closed_form = index::in_yaw_free_set(v, p.model);
    // The sweep samples 720 yaws, so it may miss a violation the closed form
    // sees only within a hair of the boundary.
    if (all_yaws != closed_form) {
      const bool near =
          index::in_yaw_free_set(v, p.model, 1e-4) && !index::in_yaw_free_set(v, p.model, -1e-4);
      ASSERT_TRUE(near) << "v = " << v.transpose() << " sweep " << all_yaws << " closed "
                        << closed_form;
    }
    (closed_form ? inside : outside)++;
  }
  EXPECT_GT(inside, 100);
  EXPECT_GT(outside, 100);
}

TEST(Flatness, InputSetBounds) {
  index::Model m;
  EXPECT_TRUE(index::in_input_set({m.Tmax, m.eps_max, -m.eps_max}, m));
  EXPECT_FALSE(index::in_input_set({m.Tmax * (1 + 1e-9), 0, 0}, m));
  EXPECT_FALSE(index::in_input_set({-1e-9, 0, 0}, m));
  EXPECT_FALSE(index::in_input_set({m.g, m.eps_max + 1e-9, 0}, m));
  EXPECT_FALSE(index::in_input_set({m.g, 0, -m.eps_max - 1e-9}, m));
}

TEST(Model, DiscreteMatricesMatchDoubleIntegrator) {
  index::Model m;
  const auto A = index::state_matrix(m);
  const auto B = index::input_matrix(m);
  // Oracle: exact integration of p'' = v over Ts from (p, pdot).
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 100; ++i) {
    index::StateVector x;
    for (int k = 0; k < 6; ++k) x(k) = n(rng);
    const index::InputVector v(n(rng), n(rng), n(rng));
    const index::StateVector next = A * x + B * v;
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(next(k), x(k) + m.Ts * x(3 + k) + 0.5 * m.Ts * m.Ts * v(k), 1e-14);
      EXPECT_NEAR(next(3 + k), x(3 + k) + m.Ts * v(k), 1e-14);
    }
  }
}

}  // namespace
}  // namespace flatmpc
