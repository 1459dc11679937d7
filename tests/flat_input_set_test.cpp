// S_v construction: the default matches SPEC's six vertices and eight facets;
// other (s1, s2) give a polytope that contains every generator point, has
// every facet supported by at least three vertices, and stays inside V*.
#include "flatmpc/partition/flat_input_set.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "flatmpc/index/flatness.hpp"

namespace flatmpc {
namespace {

constexpr double kSpecRounding = 2e-4;  // SPEC prints 4-5 significant digits

index::Model paper_model() {
  return index::Model{};
}

TEST(FlatInputSet, DefaultHasTheSpecVertices) {
  auto r = partition::build_flat_input_set(paper_model(), 5, 2);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& V = r.value().vertices;
  const std::vector<index::InputVector> expected = {{0, 0, -9.81},       {0, 0, 4.4145},
                                                    {2.4696, 0, 4.1985}, {-2.4696, 0, 4.1985},
                                                    {0, 2.4696, 4.1985}, {0, -2.4696, 4.1985}};
  ASSERT_EQ(V.rows(), 6);
  for (const auto& e : expected) {
    double best = INFINITY;
    for (Eigen::Index i = 0; i < V.rows(); ++i) {
      best = std::min(best, (V.row(i).transpose() - e).cwiseAbs().maxCoeff());
    }
    EXPECT_LE(best, kSpecRounding) << "vertex " << e.transpose() << " not found";
  }
}

TEST(FlatInputSet, DefaultHasTheSpecFacets) {
  auto r = partition::build_flat_input_set(paper_model(), 5, 2);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const index::Polytope& P = r.value().facets;
  ASSERT_EQ(P.rows(), 8);
  for (Eigen::Index i = 0; i < P.rows(); ++i) EXPECT_NEAR(P.H.row(i).norm(), 1.0, 1e-14);
  std::vector<Eigen::Vector4d> expected;
  for (double s1 : {-1.0, 1.0}) {
    for (double s2 : {-1.0, 1.0}) {
      expected.push_back({s1, s2, -0.17629, 1.7294});
      expected.push_back({0.0875 * s1, 0.0875 * s2, 1.0, 4.4145});
    }
  }
  for (Eigen::Vector4d e : expected) {
    e /= e.head<3>().norm();
    double best = INFINITY;
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      Eigen::Vector4d row;
      row << P.H.row(i).transpose(), P.h(i);
      best = std::min(best, (row - e).cwiseAbs().maxCoeff());
    }
    EXPECT_LE(best, kSpecRounding) << "facet " << e.transpose() << " not found";
  }
}

class FlatInputSetVariants : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(FlatInputSetVariants, IsAValidInnerApproximation) {
  const auto [s1, s2] = GetParam();
  const index::Model m = paper_model();
  auto r = partition::build_flat_input_set(m, s1, s2);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const index::FlatInputSet& S = r.value();
  // Oracle 1: every generator point of the construction lies in the polytope.
  const double r_max = m.Tmax * std::sin(m.eps_max);
  for (int k = 0; k < s1; ++k) {
    const double a = 2 * std::numbers::pi * k / (s1 - 1);
    for (int j = 0; j < s2; ++j) {
      const double rho = r_max * j / (s2 - 1);
      const index::InputVector cap(rho * std::cos(a), rho * std::sin(a),
                                   std::sqrt(m.Tmax * m.Tmax - rho * rho) - m.g);
      EXPECT_LE(S.facets.max_violation(cap), 1e-9) << cap.transpose();
    }
  }
  // Oracle 2: each facet is supported by >= 3 vertices and no vertex violates any.
  for (Eigen::Index f = 0; f < S.facets.rows(); ++f) {
    int on = 0;
    for (Eigen::Index i = 0; i < S.vertices.rows(); ++i) {
      const double slack = S.facets.h(f) - S.facets.H.row(f).dot(S.vertices.row(i));
      EXPECT_GE(slack, -1e-9);
      on += std::abs(slack) <= 1e-9;
    }
    EXPECT_GE(on, 3) << "facet " << f;
  }
  // Oracle 3: inside V* (SPEC tolerance), hence phi_psi(S_v) in U.
  for (Eigen::Index i = 0; i < S.vertices.rows(); ++i) {
    EXPECT_TRUE(
        index::in_yaw_free_set(S.vertices.row(i).transpose(), m, partition::kFlatSetTolerance));
  }
  // Facet normals are pairwise distinct: coplanar triangles were merged.
  for (Eigen::Index a = 0; a < S.facets.rows(); ++a) {
    for (Eigen::Index b = a + 1; b < S.facets.rows(); ++b) {
      EXPECT_GT((S.facets.H.row(a) - S.facets.H.row(b)).norm(), 1e-6);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Choices, FlatInputSetVariants,
                         ::testing::Values(std::pair{5, 2}, std::pair{5, 3}, std::pair{9, 2},
                                           std::pair{9, 4}, std::pair{4, 2}, std::pair{13, 3}));

TEST(FlatInputSet, RefusesDegenerateParameters) {
  EXPECT_FALSE(partition::build_flat_input_set(paper_model(), 3, 2).ok());
  EXPECT_FALSE(partition::build_flat_input_set(paper_model(), 5, 1).ok());
}

TEST(FlatInputSet, ReferenceSetIsTested) {
  // The V* test itself refuses points just outside the cone or the ball.
  const index::Model m = paper_model();
  const double w3 = 10.0;
  const double r = std::tan(m.eps_max) * w3;
  EXPECT_TRUE(index::in_yaw_free_set({r, 0, w3 - m.g}, m, 1e-12));
  EXPECT_FALSE(index::in_yaw_free_set({r * (1 + 1e-6), 0, w3 - m.g}, m, 1e-9));
  EXPECT_FALSE(index::in_yaw_free_set({0, 0, m.Tmax * (1 + 1e-6) - m.g}, m, 1e-9));
}

}  // namespace
}  // namespace flatmpc
