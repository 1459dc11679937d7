// The mpQP explorer on crafted problems whose explicit solution is known by
// hand (1-D clamp, 2-D box), on degenerate ones (duplicate rows: LICQ
// failure; an identically weakly active row; four planes through a vertex),
// and on the paper's problem with Np = 1. Oracles: the hand-derived laws,
// the online QP at sampled states, and the partition invariants.
#include "flatmpc/partition/explorer.hpp"

#include <gtest/gtest.h>

#include <random>
#include <sstream>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/partition/builder.hpp"
#include "flatmpc/partition/validator.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

// min 1/2 z'z - (P x)'z  s.t.  G z <= w + S x, |x_i| <= 2: the plan is the
// projection of P x onto {z : G z <= w + S x}.
index::CondensedMpqp projection_mpqp(const Eigen::MatrixXd& P, const Eigen::MatrixXd& G,
                                     const Eigen::VectorXd& w, const Eigen::MatrixXd& S) {
  index::CondensedMpqp q;
  const int nz = static_cast<int>(P.rows());
  q.H = Eigen::MatrixXd::Identity(nz, nz);
  q.F = -P;
  q.Y = Eigen::MatrixXd::Zero(6, 6);
  q.G = G;
  q.w = w;
  q.S = S;
  q.domain =
      index::box_polytope(Eigen::VectorXd::Constant(6, -2.0), Eigen::VectorXd::Constant(6, 2.0));
  q.origin.assign(G.rows(), index::RowOrigin{});
  return q;
}

std::vector<partition::BuiltRegion> explore_or_die(const index::CondensedMpqp& q, int threads = 2) {
  auto maps = index::MpqpMaps::create(q);
  EXPECT_TRUE(maps.ok());
  partition::ExplorerOptions o;
  o.threads = threads;
  auto r = partition::explore(maps.value(), o);
  EXPECT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r.value().stats.lp_failures, 0);
  return r.value().regions;
}

// Every sampled parameter lies in exactly one region (boundary tolerance
// aside), whose plan equals the QP's.
void expect_partition_matches_qp(const index::CondensedMpqp& q,
                                 const std::vector<partition::BuiltRegion>& regions, int samples) {
  auto maps = index::MpqpMaps::create(q).value();
  auto qp = index::DenseQpSolver::create(q.H, q.G).value();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int s = 0; s < samples; ++s) {
    index::StateVector x;
    for (int d = 0; d < 6; ++d) x(d) = u(rng);
    const Eigen::VectorXd f = q.F * x, b = q.w + q.S * x;
    const bool feasible = qp.solve(f, b) == index::QpOutcome::kOptimal;
    int inside = 0, strictly = 0;
    for (const auto& r : regions) {
      const auto law = maps.law(r.active).value();
      double viol = -INFINITY;
      for (int id : r.facets) viol = std::max(viol, law.rows.row(id).dot(x) - law.rhs(id));
      if (viol <= 1e-7) {
        ++inside;
        if (feasible) {
          const Eigen::VectorXd z = law.Fz * x + law.fz;
          ASSERT_LE((z - qp.z()).cwiseAbs().maxCoeff(), 1e-8) << "x = " << x.transpose();
        }
      }
      strictly += viol < -1e-7;
    }
    EXPECT_LE(strictly, 1) << "overlap at x = " << x.transpose();
    if (feasible) {
      EXPECT_GE(inside, 1) << "hole at x = " << x.transpose();
    }
  }
}

TEST(Explorer, OneDimensionalClampHasThreeRegions) {
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(1, 6), G(2, 1), S = Eigen::MatrixXd::Zero(2, 6);
  P(0, 0) = 1.0;  // z* = clamp(x1, -1, 1)
  G << 1, -1;
  const Eigen::VectorXd w = Eigen::VectorXd::Ones(2);
  const auto q = projection_mpqp(P, G, w, S);
  const auto regions = explore_or_die(q);
  ASSERT_EQ(regions.size(), 3u);
  // Sorted by active set: {} (z = x1), {0} (z = 1), {1} (z = -1).
  auto maps = index::MpqpMaps::create(q).value();
  EXPECT_TRUE(regions[0].active.empty());
  EXPECT_NEAR(maps.law(regions[0].active)->Fz(0, 0), 1.0, 1e-14);
  EXPECT_NEAR(maps.law(regions[1].active)->fz(0), 1.0, 1e-14);
  EXPECT_NEAR(maps.law(regions[2].active)->fz(0), -1.0, 1e-14);
  EXPECT_NEAR(regions[0].lower(0), -1.0, 1e-9);
  EXPECT_NEAR(regions[0].upper(0), 1.0, 1e-9);
  expect_partition_matches_qp(q, regions, 500);
}

TEST(Explorer, DuplicateRowsStillGiveThreeRegions) {
  // LICQ fails on the upper bound (two identical rows): one region must win.
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(1, 6), G(3, 1), S = Eigen::MatrixXd::Zero(3, 6);
  P(0, 0) = 1.0;
  G << 1, 1, -1;
  const auto q = projection_mpqp(P, G, Eigen::VectorXd::Ones(3), S);
  const auto regions = explore_or_die(q);
  EXPECT_EQ(regions.size(), 3u);
  expect_partition_matches_qp(q, regions, 500);
}

TEST(Explorer, IdenticallyWeaklyActiveRowGivesNoOverlap) {
  // z <= x1 is active with zero multiplier wherever z* = x1: the sets {} and
  // {2} describe the same region; exactly one is kept (the seed at x = 0 is
  // {2}, which the tie-break refuses in favour of {}).
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(1, 6), G(3, 1), S = Eigen::MatrixXd::Zero(3, 6);
  P(0, 0) = 1.0;
  G << 1, -1, 1;
  S(2, 0) = 1.0;
  Eigen::VectorXd w(3);
  w << 1, 1, 0;
  const auto q = projection_mpqp(P, G, w, S);
  // z = x1 on [-1, 1] and z = 1 beyond; below -1, z >= -1 and z <= x1
  // conflict: infeasible. So two regions, whatever the tie-break.
  const auto regions = explore_or_die(q);
  ASSERT_EQ(regions.size(), 2u);
  EXPECT_NEAR(regions[0].lower(0), -1.0, 1e-9);
  EXPECT_NEAR(regions[0].upper(0), 1.0, 1e-9);
  EXPECT_NEAR(regions[1].lower(0), 1.0, 1e-9);
  expect_partition_matches_qp(q, regions, 500);
}

TEST(Explorer, TwoDimensionalBoxHasNineRegions) {
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(2, 6), G(4, 2), S = Eigen::MatrixXd::Zero(4, 6);
  P(0, 0) = 1.0;
  P(1, 1) = 1.0;
  G << 1, 0, -1, 0, 0, 1, 0, -1;
  const auto q = projection_mpqp(P, G, Eigen::VectorXd::Ones(4), S);
  const auto regions = explore_or_die(q);
  EXPECT_EQ(regions.size(), 9u);
  expect_partition_matches_qp(q, regions, 1000);
}

TEST(Explorer, FourPlanesThroughAVertexPartitionWithoutOverlap) {
  // A square pyramid {z3 >= |z1| + |z2| - 1}: four rows meet at the apex in
  // 3-D, so the apex's multipliers are not unique (LICQ fails there).
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(3, 6), G(5, 3), S = Eigen::MatrixXd::Zero(5, 6);
  P(0, 0) = 1.0;
  P(1, 1) = 1.0;
  P(2, 2) = 1.0;
  G << 1, 1, -1, 1, -1, -1, -1, 1, -1, -1, -1, -1, 0, 0, 1;
  Eigen::VectorXd w(5);
  w << 1, 1, 1, 1, 1;
  const auto q = projection_mpqp(P, G, w, S);
  const auto regions = explore_or_die(q);
  EXPECT_GE(regions.size(), 10u);
  expect_partition_matches_qp(q, regions, 2000);
}

index::CondensedMpqp pyramid_mpqp() {
  // z3 >= |z1| + |z2| - 1 and z3 <= 1: four rows meet at the apex (0, 0, -1).
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(3, 6), G(5, 3), S = Eigen::MatrixXd::Zero(5, 6);
  P(0, 0) = 1.0;
  P(1, 1) = 1.0;
  P(2, 2) = 1.0;
  G << 1, 1, -1, 1, -1, -1, -1, 1, -1, -1, -1, -1, 0, 0, 1;
  return projection_mpqp(P, G, Eigen::VectorXd::Ones(5), S);
}

TEST(Explorer, TightRowsTheWorkingSetLeavesOutAreQueuedOnce) {
  // Below the apex the projection is the apex: four tight rows, of which
  // the QP's working set holds two (opposite faces) or three. Each row left
  // out is queued added to the set and swapped for each of its rows; a
  // second call finds them all seen.
  const auto q = pyramid_mpqp();
  auto maps = index::MpqpMaps::create(q).value();
  auto ex = partition::Explorer::create(maps, partition::ExplorerOptions{}).value();
  index::StateVector apex_below = index::StateVector::Zero();
  apex_below(2) = -1.8;
  auto qp = index::DenseQpSolver::create(q.H, q.G).value();
  ASSERT_EQ(qp.solve(q.F * apex_below, q.w + q.S * apex_below), index::QpOutcome::kOptimal);
  const int in_set = static_cast<int>(qp.active_set().size());
  ASSERT_TRUE(in_set == 2 || in_set == 3) << in_set;
  const int left_out = 4 - in_set;
  EXPECT_EQ(ex.seed_tight_sets_at(apex_below), left_out * (1 + in_set));
  EXPECT_EQ(ex.seed_tight_sets_at(apex_below), 0);
  // A state whose plan touches no row has nothing to queue.
  index::StateVector inside = index::StateVector::Zero();
  inside(2) = 0.5;
  EXPECT_EQ(ex.seed_tight_sets_at(inside), 0);
  // Seeded only there, the walk still finds the whole partition.
  ASSERT_TRUE(ex.run().ok());
  const auto regions = ex.sorted_result().regions;
  EXPECT_EQ(regions.size(), explore_or_die(q).size());
  expect_partition_matches_qp(q, regions, 2000);
}

TEST(Explorer, PaperProblemWithNpOneVerifiesAndIsThreadIndependent) {
  index::Problem p = testing::paper_problem();
  p.mpc.Np = 1;
  partition::ExplorerOptions one, two;
  one.threads = 1;
  two.threads = 2;
  auto a = partition::build_partition(p, one);
  auto b = partition::build_partition(p, two);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(a.value().data.regions.size(), 10u);
  EXPECT_EQ(index::encode_store(a.value().data), index::encode_store(b.value().data));
  auto mpc = index::ExplicitMpc::from_data(a.value().data);
  ASSERT_TRUE(mpc.ok()) << mpc.error().message;
  const partition::InvariantReport inv = partition::check_invariants(mpc.value(), 3000);
  EXPECT_TRUE(inv.ok()) << inv.first_failure << " (min radius " << inv.min_radius
                        << ", misplaced neighbours " << inv.misplaced_neighbors << ", overlaps "
                        << inv.overlaps << ", uncovered " << inv.uncovered << ", law "
                        << inv.law_mismatches << ")";
  partition::VerifyOptions vo;
  vo.samples = 3000;
  const partition::VerifyReport rep = partition::verify_against_qp(mpc.value(), vo);
  EXPECT_TRUE(rep.ok()) << rep.first_failure;
  EXPECT_GT(rep.feasible, 100);
  EXPECT_GT(rep.near_boundary, 100);
}

// A refusal names the states it found in no region, each as it is (17
// digits: the same double when read back), so that a user can ask the QP
// or `eval` about them.
TEST(Builder, ARefusalNamesItsFirstUncoveredStates) {
  partition::CertificateStats c;
  c.rounds = 3;
  c.facet_points = 1000;
  c.uncovered = 4;
  EXPECT_EQ(partition::describe_holes(c).find("the first"), std::string::npos);
  index::StateVector a, b;
  a << 1.4563069590188975, -1.4125856211967818, -1.4829917797161976, 0.33056138132345214,
      -0.33690653215834748, -0.38734722760392187;
  b = -a;
  c.first_uncovered = {a, b};
  const std::string text = partition::describe_holes(c);
  EXPECT_NE(text.find("4 feasible states beyond facets are in no region"), std::string::npos);
  const auto at = text.find("x = [");
  ASSERT_NE(at, std::string::npos) << text;
  std::string list = text.substr(at + 5);
  for (char& ch : list) {
    if (ch == '[' || ch == ']' || ch == ',') ch = ' ';
  }
  std::istringstream in(list);
  for (const index::StateVector* want : {&a, &b}) {
    for (int d = 0; d < 6; ++d) {
      double got = 0;
      ASSERT_TRUE(in >> got) << text;
      EXPECT_EQ(got, (*want)(d)) << text;
    }
  }
}

}  // namespace
}  // namespace flatmpc
