// The facade <flatmpc/flatmpc.hpp>: opening stores (good, missing, corrupt),
// choosing locators, and answers equal to the layer below (index::evaluate
// with the sequential search) for every locator, from several threads.
#include "flatmpc/flatmpc.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <thread>

#include "flatmpc/index/flatness.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

const std::string& np2_store() {
  return testing::store_with_horizon(2);
}

TEST(Controller, OpensAStoreAndAnswersLikeTheIndexLayer) {
  auto ctl = Controller::open(np2_store());
  ASSERT_TRUE(ctl) << ctl.error().message;
  EXPECT_EQ(ctl.value().locator().name(), index::kDefaultLocator);
  // The store file's own count (not a number one build once gave).
  auto data = index::read_store(np2_store());
  ASSERT_TRUE(data) << data.error().message;
  EXPECT_EQ(ctl.value().regions(), data.value().regions.size());
  const auto linear = index::make_locator("linear", ctl.value().mpc());
  std::mt19937_64 rng(7);
  for (const std::string& name : Controller::locator_names()) {
    auto other = ctl.value().with_locator(name);
    ASSERT_TRUE(other) << name;
    EXPECT_EQ(&other.value().mpc(), &ctl.value().mpc()) << "the store is shared";
    for (int i = 0; i < 2000; ++i) {
      const StateVector x = testing::random_state_in_box(rng);
      Control a, b;
      const EvalStatus sa =
          other.value().evaluate(x, 0.3, &a, LookupMode::kNearest, -1, index::Detail::kPlan);
      const EvalStatus sb = index::evaluate(ctl.value().mpc(), *linear, x, 0.3,
                                            LookupMode::kNearest, &b, -1, index::Detail::kPlan);
      ASSERT_EQ(sa, sb) << name;
      ASSERT_LE((a.sequence - b.sequence).cwiseAbs().maxCoeff(), 1e-8) << name;
      ASSERT_NEAR(a.u.thrust, b.u.thrust, 1e-8) << name;
      ASSERT_EQ(a.fallback, b.fallback) << name;
    }
  }
}

// A NaN or an infinity is refused before any locator sees it, in both modes.
TEST(Controller, NonFiniteInputIsRefused) {
  auto ctl = Controller::open(np2_store());
  ASSERT_TRUE(ctl) << ctl.error().message;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (const std::string& name : Controller::locator_names()) {
    auto c = ctl.value().with_locator(name);
    ASSERT_TRUE(c) << name;
    for (int i = 0; i < 6; ++i) {
      StateVector x = StateVector::Zero();
      x(i) = i % 2 ? inf : nan;
      Control out;
      out.region = 12345;
      for (LookupMode mode : {LookupMode::kStrict, LookupMode::kNearest}) {
        EXPECT_EQ(c.value().evaluate(x, 0.0, &out, mode, 0), EvalStatus::kInvalidInput) << name;
        EXPECT_EQ(out.region, 12345) << name << ": out was touched";
      }
    }
    Control out;
    EXPECT_EQ(c.value().evaluate(StateVector::Zero(), nan, &out), EvalStatus::kInvalidInput);
    EXPECT_EQ(c.value().evaluate(StateVector::Zero(), 0.0, &out), EvalStatus::kOk) << name;
  }
}

// Nearest mode evaluates a law only where it is valid: outside X, at the
// clipped state when a region holds it; otherwise at a point of the nearest
// region. So the plan is in S_v before any clipping, and a vehicle far
// outside, falling fast, is told to brake (full thrust up), not to fall.
TEST(Controller, NearestModeUsesLawsWhereTheyHold) {
  auto ctl = Controller::open(np2_store());
  ASSERT_TRUE(ctl) << ctl.error().message;
  const auto& mpc = ctl.value().mpc();
  const auto& sv = mpc.problem().sv.facets;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> far(-40.0, 40.0);
  int clipped_inside = 0;
  for (int i = 0; i < 3000; ++i) {
    StateVector x;
    for (int k = 0; k < 6; ++k) x(k) = far(rng);
    Control c;
    ASSERT_EQ(ctl.value().evaluate(x, 0.2, &c, LookupMode::kNearest, -1, index::Detail::kPlan),
              EvalStatus::kOk);
    ASSERT_EQ(c.sequence.size(), 3 * mpc.problem().mpc.Np);
    ASSERT_TRUE(c.fallback);
    for (int k = 0; k < c.sequence.size(); k += 3)
      ASSERT_LE(sv.max_violation(c.sequence.segment(k, 3)), 1e-9) << x.transpose();
    ASSERT_TRUE(index::in_input_set(c.u, mpc.problem().model));
    const StateVector xc = mpc.clip_into_domain(x);
    Control strict;
    if (ctl.value().evaluate(xc, 0.2, &strict, LookupMode::kStrict, -1, index::Detail::kPlan) ==
        EvalStatus::kOk) {
      ++clipped_inside;
      ASSERT_LE((strict.sequence - c.sequence).cwiseAbs().maxCoeff(), 1e-9);
    }
  }
  EXPECT_GT(clipped_inside, 100);
  StateVector falling;
  falling << 0.3, -0.2, -60.0, 0.1, 0.0, -30.0;
  Control c;
  ASSERT_EQ(ctl.value().evaluate(falling, 0.0, &c, LookupMode::kNearest), EvalStatus::kOk);
  EXPECT_GT(c.v(2), 4.0) << "v = " << c.v.transpose();  // S_v's top is 4.41 m/s^2
  EXPECT_NEAR(c.u.thrust, mpc.problem().model.Tmax, 0.5);
}

TEST(Controller, RefusesMissingCorruptAndUnknown) {
  auto missing = Controller::open("/nonexistent/dir/x.fmpc");
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("/nonexistent/dir/x.fmpc"), std::string::npos);

  const std::string bad = testing::temp_path("bad") + ".fmpc";
  std::ofstream(bad) << "not a store";
  EXPECT_FALSE(Controller::open(bad));
  std::filesystem::remove(bad);

  auto unknown = Controller::open(np2_store(), "kdtree9");
  ASSERT_FALSE(unknown);
  EXPECT_NE(unknown.error().message.find("kdtree9"), std::string::npos);
}

TEST(Controller, ConcurrentReadersAgreeWithOne) {
  auto ctl = Controller::open(np2_store(), "walk");
  ASSERT_TRUE(ctl);
  const Controller& c = ctl.value();
  std::mt19937_64 rng(11);
  std::vector<StateVector> xs;
  for (int i = 0; i < 3000; ++i) xs.push_back(testing::random_state_in_box(rng));
  std::vector<int> expected;
  for (const StateVector& x : xs) {
    Control out;
    expected.push_back(c.evaluate(x, 0.0, &out) == EvalStatus::kOk ? out.region : -1);
  }
  std::vector<int> wrong(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      int last = -1;
      for (size_t i = 0; i < xs.size(); ++i) {
        Control out;
        const int got = c.evaluate(xs[i], 0.0, &out, LookupMode::kStrict, last) == EvalStatus::kOk
                            ? out.region
                            : -1;
        last = got;
        if (got != expected[i] &&
            (got < 0 || expected[i] < 0 ||
             c.mpc().regions()[got].violation(xs[i]) > index::kBoundaryTolerance))
          ++wrong[t];
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int w : wrong) EXPECT_EQ(w, 0);
}

}  // namespace
}  // namespace flatmpc
