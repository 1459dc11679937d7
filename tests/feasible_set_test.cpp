// The coverage certificate's test of the feasible set's boundary
// (FeasibleSetOracle) where the QP's own tolerances mislead it: near the
// boundary of the sv_5_3 setting (s1 = 5, s2 = 3) a nearly dependent working
// set left the QP's "optimal" plan 3.5e-5 to 3e-4 outside its own rows, with
// multipliers of 1e12-1e14, at states where no plan exists. The certificate
// took 806 such states for feasible states in no region: most of the 817
// holes of issue 27. GLPK's simplex is the oracle.
#include "flatmpc/partition/feasible_set.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "flatmpc/partition/lp.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

index::CondensedMpqp sv_5_3_mpqp() {
  std::ifstream in(testing::data_path("paper.json"));
  std::stringstream text;
  text << in.rdbuf();
  std::string json = text.str();
  const std::string paper = "\"s1\": 5, \"s2\": 2";
  const size_t at = json.find(paper);
  EXPECT_NE(at, std::string::npos);
  if (at != std::string::npos) json.replace(at, paper.size(), "\"s1\": 5, \"s2\": 3");
  auto problem = partition::parse_config(json);
  EXPECT_TRUE(problem.ok()) << problem.error().message;
  return index::condense(problem.value());
}

// A point 1e-6 beyond facet 12 of the sv_5_3 region {4, 5, 12, 16, 24, 26,
// 48, 56, 61}, along the facet's normal from the region's centre.
Eigen::VectorXd beyond_the_boundary() {
  Eigen::VectorXd x(6);
  x << 1.4839960836789594, 1.3519077408138331, -1.4221389036547802, 0.2440455818540723,
      0.61015918422628124, -0.8151071879522207;
  return x;
}

TEST(FeasibleSet, AStateWhereTheQpLostItsRowsIsInfeasible) {
  const index::CondensedMpqp q = sv_5_3_mpqp();
  const Eigen::VectorXd x = beyond_the_boundary();
  // The oracle: no plan holds the rows, even untightened.
  auto simplex = partition::LpSolver::create(q.G);
  ASSERT_TRUE(simplex.ok());
  const Eigen::VectorXd none = Eigen::VectorXd::Zero(q.num_decisions());
  ASSERT_EQ(simplex.value().minimize_by_simplex(none, q.w + q.S * x),
            partition::LpOutcome::kInfeasible);

  auto oracle = partition::FeasibleSetOracle::create(q, {});
  ASSERT_TRUE(oracle.ok()) << oracle.error().message;
  EXPECT_EQ(oracle.value().decide(x), index::QpOutcome::kInfeasible);
  EXPECT_TRUE(oracle.value().decided_by_simplex());

  // Without GLPK the state stays undecided: never feasible, never the boundary.
  partition::FeasibilityOptions no_simplex;
  no_simplex.simplex_fallback = false;
  auto qp_only = partition::FeasibleSetOracle::create(q, no_simplex);
  ASSERT_TRUE(qp_only.ok());
  EXPECT_EQ(qp_only.value().decide(x), index::QpOutcome::kIterationLimit);
}

// The QP's side of the same state: whatever it answers, "optimal" must come
// with a plan that holds its working set's rows.
TEST(FeasibleSet, TheQpCallsNoPlanOptimalThatMissesItsOwnRows) {
  const index::CondensedMpqp q = sv_5_3_mpqp();
  const Eigen::VectorXd x = beyond_the_boundary();
  auto qp = index::DenseQpSolver::create(q.H, q.G);
  ASSERT_TRUE(qp.ok());
  const index::QpOutcome o = qp.value().solve(q.F * x, q.w + q.S * x);
  EXPECT_NE(o, index::QpOutcome::kOptimal)
      << "worst row " << (q.w + q.S * x - q.G * qp.value().z()).minCoeff();
}

TEST(FeasibleSet, AStateWellInsideIsFeasible) {
  const index::CondensedMpqp q = sv_5_3_mpqp();
  auto oracle = partition::FeasibleSetOracle::create(q, {});
  ASSERT_TRUE(oracle.ok());
  EXPECT_EQ(oracle.value().decide(Eigen::VectorXd::Zero(6)), index::QpOutcome::kOptimal);
  EXPECT_FALSE(oracle.value().decided_by_simplex());
}

TEST(FeasibleSet, ANegativeMarginIsRefused) {
  partition::FeasibilityOptions bad;
  bad.margin = -1.0;
  auto oracle = partition::FeasibleSetOracle::create(sv_5_3_mpqp(), bad);
  ASSERT_FALSE(oracle.ok());
  EXPECT_NE(oracle.error().message.find("margin"), std::string::npos);
}

}  // namespace
}  // namespace flatmpc
