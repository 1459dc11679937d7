// The coverage certificate and the invariant checker on the paper's store,
// and on stores with a region taken out (the certificate must find the hole
// and name the missing region's active set: the QP at the hole is the
// oracle). Also the two states of issue 13 that the session-4 store left in
// no region: every locator must now give the QP's answer there.
#include "flatmpc/partition/coverage.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "flatmpc/index/distinct_laws.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/index/region_points.hpp"
#include "flatmpc/partition/builder.hpp"
#include "flatmpc/partition/validator.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

constexpr double kLawTol = 1e-6;  // SPEC section 2

// Under AddressSanitizer building the paper's store and every locator on it
// takes minutes (321 s for the first case alone): the sanitizer build checks
// the same code on the Np = 2 store, the Release suite on the paper's.
#if defined(__SANITIZE_ADDRESS__)
constexpr int kHorizon = 2;
#else
constexpr int kHorizon = 3;
#endif

const index::ExplicitMpc& paper_mpc() {
  static const index::ExplicitMpc mpc =
      index::ExplicitMpc::load(testing::store_with_horizon(kHorizon)).value();
  return mpc;
}

TEST(Coverage, ThePapersStoreIsCertified) {
  const index::ExplicitMpc& mpc = paper_mpc();
  auto rep = partition::certify_coverage(mpc, {});
  ASSERT_TRUE(rep.ok()) << rep.error().message;
  const partition::CoverageReport& r = rep.value();
  EXPECT_EQ(r.uncovered, 0) << "first uncovered state: "
                            << (r.uncovered_points.empty()
                                    ? std::string("-")
                                    : std::to_string(r.uncovered_points[0].x(0)) + ", ...");
  EXPECT_EQ(r.lp_failures, 0);
  EXPECT_EQ(r.unknown, 0);
  EXPECT_TRUE(r.ok());
  EXPECT_EQ(r.regions, static_cast<long long>(mpc.regions().size()));
  EXPECT_GT(r.facet_points, 8 * r.facets);  // the centre and up to ten probes per facet
  EXPECT_GT(r.by_neighbor, r.facet_points / 2);
  EXPECT_GT(r.boundary, 0);  // the feasible set ends somewhere
}

// A probe whose QP stops on its iteration limit has decided nothing: it is
// counted unknown and fails the certificate, never taken as the feasible
// set's boundary (issue 27; it once counted as infeasible). Forced here
// with a limit of 2 working-set changes on the Np = 1 store; with the
// simplex fallback on (the default) GLPK decides those points instead.
TEST(Coverage, AProbeTheQpCannotDecideFailsTheCertificate) {
  const auto loaded = index::ExplicitMpc::load(testing::store_with_horizon(1));
  ASSERT_TRUE(loaded.ok());
  partition::CoverageOptions strangled;
  strangled.feasibility.qp.max_iterations = 2;
  strangled.feasibility.simplex_fallback = false;
  auto rep = partition::certify_coverage(loaded.value(), strangled);
  ASSERT_TRUE(rep.ok()) << rep.error().message;
  EXPECT_GT(rep.value().unknown, 0);
  EXPECT_FALSE(rep.value().ok());
  strangled.feasibility.simplex_fallback = true;
  auto rescued = partition::certify_coverage(loaded.value(), strangled);
  ASSERT_TRUE(rescued.ok());
  EXPECT_EQ(rescued.value().unknown, 0);
  EXPECT_EQ(rescued.value().decided_by_simplex, rep.value().unknown);
  EXPECT_TRUE(rescued.value().ok());
  auto fair = partition::certify_coverage(loaded.value(), {});
  ASSERT_TRUE(fair.ok());
  EXPECT_EQ(fair.value().unknown, 0);
  EXPECT_TRUE(fair.value().ok());
  EXPECT_LT(fair.value().boundary, rep.value().boundary + rep.value().unknown + 1);
}

// States just beyond every facet of the thinnest regions (where a hole
// once hid, near the corners of X; generated from the store being tested,
// not pinned from one old build), and their mirror images under the x-y
// symmetry of the problem: wherever the QP is feasible, every locator
// answers it.
TEST(Coverage, StatesJustBeyondTheThinnestRegionsGetTheQpAnswerFromEveryLocator) {
  const index::ExplicitMpc& mpc = paper_mpc();
  auto online = index::OnlineMpc::create(mpc.problem());
  ASSERT_TRUE(online.ok());
  const std::vector<index::InteriorPoint> centres = index::region_centres(mpc);
  std::vector<int> order(centres.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return centres[a].radius < centres[b].radius; });
  std::vector<index::StateVector> states;
  for (int k = 0; k < 40 && k < static_cast<int>(order.size()); ++k) {
    const int id = order[k];
    for (const index::StateVector& x :
         index::facet_points(mpc, id, centres[id].x, /*inset=*/-1e-6)) {
      states.push_back(x);
      index::StateVector mirror;
      mirror << x(1), x(0), x(2), x(4), x(3), x(5);
      states.push_back(mirror);
    }
  }
  ASSERT_GT(states.size(), 400u);
  std::vector<std::unique_ptr<index::Locator>> locators;
  for (const std::string& name : index::locator_names())
    locators.push_back(index::make_locator(name, mpc));
  int feasible = 0;
  for (const index::StateVector& x : states) {
    if (mpc.problem().mpc.X.max_violation(x) > 0) continue;
    index::Control qp;
    const index::EvalStatus qs = online.value().evaluate(x, 0.0, index::LookupMode::kStrict, &qp);
    ASSERT_NE(qs, index::EvalStatus::kFailed) << x.transpose();
    if (qs != index::EvalStatus::kOk) continue;
    ++feasible;
    for (const auto& loc : locators) {
      const std::string name = loc->name();
      index::Control ex;
      ASSERT_EQ(index::evaluate(mpc, *loc, x, 0.0, index::LookupMode::kStrict, &ex, -1,
                                index::Detail::kPlan),
                index::EvalStatus::kOk)
          << name << " finds no region at " << x.transpose();
      EXPECT_LE((ex.sequence - qp.sequence).cwiseAbs().maxCoeff(), kLawTol) << name;
    }
  }
  EXPECT_GT(feasible, 200);  // most of them lie in a neighbour, not beyond the feasible set
}

TEST(Invariants, ThePapersStoreHoldsThem) {
  const index::ExplicitMpc& mpc = paper_mpc();
  const partition::InvariantReport inv = partition::check_invariants(mpc, 1000);
  EXPECT_TRUE(inv.ok()) << inv.first_failure;
  EXPECT_GT(inv.min_radius, 0.0);
  EXPECT_EQ(inv.misplaced_neighbors, 0);
  EXPECT_EQ(inv.overlaps, 0);
  EXPECT_EQ(inv.uncovered, 0);
  EXPECT_EQ(inv.law_mismatches, 0);
  // Most interior facets name the region across them.
  EXPECT_GT(inv.facet_neighbors, static_cast<long long>(mpc.regions().size()) * 5);
}

// Regions of the Np = 2 store taken out one at a time: the certificate must
// report feasible states in no region, and the QP's active set at one of them
// must be the removed region's.
TEST(Coverage, FindsTheHoleLeftByARemovedRegion) {
  auto data = index::read_store(testing::store_with_horizon(2));
  ASSERT_TRUE(data.ok()) << data.error().message;
  const auto full = index::ExplicitMpc::from_data(data.value()).value();
  int tried = 0;
  for (int victim = 1; victim < static_cast<int>(full.regions().size()) && tried < 3;
       victim += 397) {
    ++tried;
    index::StoreData holed = data.value();
    const std::vector<int> removed = holed.regions[victim].active;
    holed.regions.erase(holed.regions.begin() + victim);
    auto mpc = index::ExplicitMpc::from_data(std::move(holed));
    ASSERT_TRUE(mpc.ok()) << mpc.error().message;
    auto rep = partition::certify_coverage(mpc.value(), {});
    ASSERT_TRUE(rep.ok());
    EXPECT_GT(rep.value().uncovered, 0) << "region " << victim << " removed, no hole found";
    bool named = false;
    for (const auto& u : rep.value().uncovered_points) named = named || u.active == removed;
    EXPECT_TRUE(named) << "no uncovered state has the removed region's active set";
  }
}

// Distinct laws against a pairwise comparison of every two regions.
TEST(DistinctLaws, MatchAPairwiseComparison) {
  const auto mpc = index::ExplicitMpc::load(testing::store_with_horizon(2)).value();
  const auto& regions = mpc.regions();
  constexpr double kTol = 1e-9;
  // The oracle's laws: each region's full law solved again from its active set.
  std::vector<index::ActiveSetLaw> laws;
  for (const index::Region& r : regions) laws.push_back(mpc.maps().law(r.active).value());
  auto same_move = [&](size_t a, size_t b) {
    return (laws[a].Fz.topRows<3>() - laws[b].Fz.topRows<3>()).cwiseAbs().maxCoeff() <= kTol &&
           (laws[a].fz.head<3>() - laws[b].fz.head<3>()).cwiseAbs().maxCoeff() <= kTol;
  };
  auto same_plan = [&](size_t a, size_t b) {
    return (laws[a].Fz - laws[b].Fz).cwiseAbs().maxCoeff() <= kTol &&
           (laws[a].fz - laws[b].fz).cwiseAbs().maxCoeff() <= kTol;
  };
  int plans = 0, moves = 0;
  for (size_t i = 0; i < regions.size(); ++i) {
    bool seen_plan = false, seen_move = false;
    for (size_t j = 0; j < i && !(seen_plan && seen_move); ++j) {
      seen_plan = seen_plan || same_plan(i, j);
      seen_move = seen_move || same_move(i, j);
    }
    plans += !seen_plan;
    moves += !seen_move;
  }
  const index::DistinctLaws d = index::distinct_laws(mpc, kTol);
  EXPECT_EQ(d.plans, plans);
  EXPECT_EQ(d.first_moves, moves);
  EXPECT_EQ(mpc.distinct_plans(), plans);
  EXPECT_LT(moves, plans);  // the first move is shared far more than the plan
  ASSERT_EQ(d.first_move_of_region.size(), regions.size());
  for (size_t i = 0; i < regions.size(); ++i) {
    for (size_t j = i + 1; j < regions.size(); j += 97) {
      EXPECT_EQ(d.first_move_of_region[i] == d.first_move_of_region[j], same_move(i, j))
          << "regions " << i << " and " << j;
    }
  }
}

TEST(Coverage, OptionsAreChecked) {
  partition::CoverageOptions o;
  EXPECT_TRUE(o.is_valid().ok());
  o.step_out = 1e-9;  // inside the boundary tolerance: the region itself would hold the point
  EXPECT_FALSE(o.is_valid().ok());
  o = {};
  o.edge_share = 1.0;
  EXPECT_FALSE(o.is_valid().ok());
  EXPECT_FALSE(partition::certify_coverage(paper_mpc(), {}, {-1}).ok());
}

TEST(Builder, SummaryCountsTheCertificate) {
  index::Problem p = testing::paper_problem();
  p.mpc.Np = 2;
  auto built = partition::build_partition(p, {});
  ASSERT_TRUE(built.ok());
  const partition::CertificateStats& c = built.value().certificate;
  EXPECT_TRUE(c.certified());
  EXPECT_GE(c.rounds, 1);
  EXPECT_GT(c.facet_points, 1000);
  EXPECT_EQ(c.uncovered, 0);
}

}  // namespace
}  // namespace flatmpc
