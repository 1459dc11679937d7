// Every locator against the paper's sequential search (linear) on 100,000
// states of the paper's setup with Np = 2 (1,523 regions): uniform in X,
// within 1e-6 of region facets on either side, and along closed-loop
// trajectories where the walk starts from the previous region. Also
// concurrent readers on one locator (run under the sanitizers in CI).
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/region_points.hpp"
#include "flatmpc/index/tree_locator.hpp"

#include <gtest/gtest.h>

#include <random>
#include <thread>

#include "flatmpc/partition/builder.hpp"
#include "state_samples.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

using testing::Sample;
using testing::samples;

const index::ExplicitMpc& np2_mpc() {
  static const index::ExplicitMpc mpc = [] {
    index::Problem p = testing::paper_problem();
    p.mpc.Np = 2;
    auto built = partition::build_partition(p, {});
    return index::ExplicitMpc::from_data(std::move(built).value().data).value();
  }();
  return mpc;
}

void expect_same_answer(const index::ExplicitMpc& mpc, const index::StateVector& x, int expected,
                        int got, const std::string& who) {
  if (expected == got) return;
  // Only on a shared facet may two regions both hold x; their laws agree there.
  ASSERT_GE(expected, 0) << who << " found " << got
                         << " where linear found none, x = " << x.transpose();
  ASSERT_GE(got, 0) << who << " found none where linear found " << expected
                    << ", x = " << x.transpose();
  index::Control a, b;
  mpc.control_in(expected, x, 0.0, &a);
  mpc.control_in(got, x, 0.0, &b);
  mpc.plan_in(expected, x, &a.sequence);
  mpc.plan_in(got, x, &b.sequence);
  ASSERT_LE((a.sequence - b.sequence).cwiseAbs().maxCoeff(), 1e-8)
      << who << " at x = " << x.transpose();
  ASSERT_LE(mpc.regions()[got].violation(x), index::kBoundaryTolerance);
}

TEST(Locators, AgreeWithLinearOnAHundredThousandStates) {
  const index::ExplicitMpc& mpc = np2_mpc();
  const std::vector<Sample> s = samples(mpc, 40000, 30000, 300, 100);
  ASSERT_GE(s.size(), 100000u);
  std::vector<int> expected(s.size());
  int inside = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    expected[i] = mpc.locate_first_hit(s[i].x);
    inside += expected[i] >= 0;
  }
  EXPECT_GT(inside, 60000);
  for (const std::string& name : index::locator_names()) {
    auto loc = index::make_locator(name, mpc);
    ASSERT_TRUE(loc) << name;
    index::LocateStats stats;
    for (size_t i = 0; i < s.size(); ++i) {
      const int got = loc->locate(s[i].x, s[i].hint, &stats);
      expect_same_answer(mpc, s[i].x, expected[i], got, name);
    }
    EXPECT_GT(stats.candidates, 0) << name;
  }
  EXPECT_EQ(index::make_locator("nope", mpc), nullptr);
}

// States far outside X, some beyond single precision (the walk steers in
// float): every locator still gives the sequential search's answer.
TEST(Locators, StatesBeyondSinglePrecisionAgree) {
  const index::ExplicitMpc& mpc = np2_mpc();
  std::mt19937_64 rng(5);
  std::vector<Sample> s;
  for (double scale : {10.0, 1e20, 1e39, 1e300}) {
    for (int i = 0; i < 50; ++i) {
      index::StateVector x = testing::random_state_in_box(rng);
      x(i % index::kStateDim) *= scale;
      s.push_back({x, i % 3 == 0 ? 0 : -1});
    }
  }
  for (const std::string& name : index::locator_names()) {
    auto loc = index::make_locator(name, mpc);
    for (const Sample& q : s) {
      expect_same_answer(mpc, q.x, mpc.locate_first_hit(q.x), loc->locate(q.x, q.hint), name);
    }
  }
}

// One interior point of every region and points just inside its facets
// (the states a point-location structure finds hardest, issue 26): the
// grid gives the sequential search's answer, and where its facet walk
// fails the walk along a segment answers, so it seldom needs its R-tree.
TEST(Locators, GridSeldomFallsBackAtTheRegionsOwnPoints) {
  const index::ExplicitMpc& mpc = np2_mpc();
  auto grid = index::make_locator("grid", mpc);
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  long long states = 0, fallbacks = 0;
  for (int id = 0; id < mpc.num_regions(); ++id) {
    std::vector<index::StateVector> points = index::facet_points(mpc, id, centres[id].x);
    points.push_back(centres[id].x);
    for (const index::StateVector& x : points) {
      index::LocateStats stats;
      const int got = grid->locate(x, -1, &stats);
      expect_same_answer(mpc, x, mpc.locate_first_hit(x), got, "grid");
      ++states;
      fallbacks += stats.fell_back;
    }
  }
  // Measured: 0 of 21,233 fall back (1,105 before the walk along a
  // segment).
  EXPECT_GT(states, 15000);
  EXPECT_LE(fallbacks, states / 200);
}

// The paper's store (20,125 regions), at every region's centre: the grid's
// walk starts from the region whose centre lies nearest (the seed tree), so
// it tests two regions at the median (the hub, then that one) instead of
// ten, and gives the sequential search's answer (checked at every tenth).
// Not under the sanitizers, where building this store takes minutes.
TEST(Locators, GridStartsWhereTheRegionsCentreIsAtThePaperStoresCentres) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "the paper's store is built only without the sanitizers";
#endif
  index::Problem p = testing::paper_problem();
  auto built = partition::build_partition(p, {});
  ASSERT_TRUE(built) << built.error().message;
  const index::ExplicitMpc mpc =
      index::ExplicitMpc::from_data(std::move(built).value().data).value();
  ASSERT_GT(mpc.num_regions(), 20000);
  auto grid = index::make_locator("grid", mpc);
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  long long states = 0, tested = 0, most = 0, fallbacks = 0;
  for (int id = 0; id < mpc.num_regions(); ++id) {
    if (centres[id].radius <= 0.0) continue;
    const index::StateVector& x = centres[id].x;
    index::LocateStats stats;
    const int got = grid->locate(x, -1, &stats);
    ASSERT_GE(got, 0) << "region " << id;
    ASSERT_LE(mpc.region(got).violation(x), index::kBoundaryTolerance);
    if (id % 10 == 0) expect_same_answer(mpc, x, mpc.locate_first_hit(x), got, "grid");
    ++states;
    tested += stats.candidates;
    most = std::max(most, stats.candidates);
    fallbacks += stats.fell_back;
  }
  // Measured: 2.00 regions tested a centre on average (the hub, then the
  // region of the nearest centre in x's fine cell: its own), at most 4, no
  // fallback (2.01 and 27 with the k-d tree alone, 10.5 and 63 with the
  // walk from the cell's seed).
  EXPECT_GT(states, 20000);
  EXPECT_LE(tested, 21 * states / 10);
  EXPECT_LE(most, 8);
  EXPECT_EQ(fallbacks, 0);
}

// A state beyond a supporting half-space of the feasible set is outside
// every region, and the grid says so from K's rows instead of walking along
// segments and asking its R-tree (feasible_set_rows.hpp). It must still
// agree with the R-tree just beyond K's boundary, where a sharp region holds
// states within its tolerance: the margin is there for those.
TEST(Locators, GridTellsStatesBeyondTheFeasibleSetFromItsRows) {
  const index::ExplicitMpc& mpc = np2_mpc();
  auto grid = index::make_locator("grid", mpc);
  auto rtree = index::make_locator("rtree", mpc);
  Eigen::VectorXd lo, hi;
  mpc.problem().mpc.X.axis_bounds(&lo, &hi);
  std::mt19937_64 random(21);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  long long outside = 0, tested = 0, fallbacks = 0;
  for (int k = 0; k < 20000; ++k) {
    index::StateVector x;
    for (int d = 0; d < index::kStateDim; ++d) x(d) = lo(d) + unit(random) * (hi(d) - lo(d));
    if (rtree->locate(x, -1, nullptr) >= 0) continue;
    index::LocateStats stats;
    ASSERT_EQ(grid->locate(x, -1, &stats), -1) << "state " << k;
    ++outside;
    tested += stats.candidates;
    fallbacks += stats.fell_back;
  }
  // Measured: 3.7 regions tested, 19 of 954 fall back to the R-tree (11.8
  // and all 954 without the rows).
  ASSERT_GT(outside, 500);
  EXPECT_LE(tested, 5 * outside);
  EXPECT_LE(fallbacks, outside / 25);
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  long long near = 0;
  for (int id = 0; id < mpc.num_regions(); id += 3) {
    const index::Region r = mpc.region(id);
    if (centres[id].radius <= 0.0) continue;
    for (int f = 0; f < r.H.rows(); ++f) {
      if (r.facet_neighbor[f] >= 0) continue;  // inside the feasible set
      for (const index::StateVector& p : index::facet_points(mpc, id, centres[id].x)) {
        for (const double beyond : {1e-7, 2e-6, 2e-5, 2e-4}) {
          const index::StateVector x = p + beyond * r.H.row(f).transpose();
          ASSERT_EQ(grid->locate(x, -1, nullptr) >= 0, rtree->locate(x, -1, nullptr) >= 0)
              << "region " << id << " facet " << f << " beyond " << beyond;
          ++near;
        }
      }
    }
  }
  EXPECT_GT(near, 1000);
}

TEST(Locators, WalkFromThePreviousRegionRarelyFallsBack) {
  const index::ExplicitMpc& mpc = np2_mpc();
  const std::vector<Sample> s = samples(mpc, 0, 0, 100, 100);
  auto walk = index::make_locator("walk", mpc);
  long long fallbacks = 0, steps = 0;
  for (const Sample& q : s) {
    index::LocateStats st;
    walk->locate(q.x, q.hint, &st);
    fallbacks += st.fell_back;
    steps += st.walk_steps;
  }
  EXPECT_LT(fallbacks, static_cast<long long>(s.size()) / 10);
  EXPECT_LT(steps, static_cast<long long>(s.size()) * 2);
}

TEST(TreeLocator, WorstCaseIsTheReportedShape) {
  const index::ExplicitMpc& mpc = np2_mpc();
  index::TreeOptions options;
  const index::TreeLocator tree(mpc, options);
  const index::TreeShape& shape = tree.shape();
  EXPECT_LE(shape.depth, options.max_depth);
  EXPECT_GT(shape.leaves, 1);
  EXPECT_EQ(shape.nodes, 2 * shape.leaves - 1);
  EXPECT_GE(shape.entries, static_cast<long long>(mpc.regions().size()));
  // No query inside X tests more regions than the fullest leaf holds, and
  // every region is listed somewhere.
  const std::vector<Sample> s = samples(mpc, 20000, 10000, 0, 0);
  Eigen::VectorXd lo, hi;
  mpc.problem().mpc.X.axis_bounds(&lo, &hi);
  int inside = 0;
  for (const Sample& q : s) {
    // Outside X the tree hands over to the sequential search.
    if ((q.x.array() < lo.array()).any() || (q.x.array() > hi.array()).any()) continue;
    ++inside;
    index::LocateStats st;
    tree.locate(q.x, -1, &st);
    ASSERT_LE(st.candidates, shape.max_leaf);
  }
  EXPECT_GT(inside, 25000);
  EXPECT_GT(tree.memory_bytes(), 0u);
}

TEST(Locators, ConcurrentReadersAgree) {
  const index::ExplicitMpc& mpc = np2_mpc();
  const std::vector<Sample> s = samples(mpc, 4000, 0, 20, 50);
  auto rtree = index::make_locator("rtree", mpc);
  auto walk = index::make_locator("walk", mpc);
  std::vector<int> expected(s.size());
  for (size_t i = 0; i < s.size(); ++i) expected[i] = rtree->locate(s[i].x);
  std::vector<long long> wrong(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (size_t i = t; i < s.size(); i += 2) {
        const int a = rtree->locate(s[i].x);
        const int b = walk->locate(s[i].x, s[i].hint);
        wrong[t] +=
            (a != expected[i]) + (b >= 0 && expected[i] >= 0 &&
                                  mpc.regions()[b].violation(s[i].x) > index::kBoundaryTolerance);
      }
    });
  }
  for (auto& th : threads) th.join();
  for (long long w : wrong) EXPECT_EQ(w, 0);
}

}  // namespace
}  // namespace flatmpc
