// Waypoint missions: the file format and its refusals, the tracker's
// reach-and-hold rule on scripted positions (the oracle is the rule worked
// out by hand), and a closed loop on the Np = 2 store: the law is evaluated
// at the error state to the current waypoint (a recording source checks it),
// every waypoint is reached in order with every input in U, and the CSV
// gains ref_x,ref_y,ref_z.
#include "flatmpc/client/mission.hpp"

#include <gtest/gtest.h>

#include <sstream>

#include "flatmpc/client/control_sources.hpp"
#include "flatmpc/client/simulator.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/flatness.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

TEST(Mission, ParsesWaypoints) {
  auto w = client::parse_waypoints(
      R"({"waypoints": [{"p": [1, 0, 0.5], "hold_s": 2.0}, {"p": [0, -1, 0], "hold_s": 0}]})");
  ASSERT_TRUE(w) << w.error().message;
  ASSERT_EQ(w.value().size(), 2u);
  EXPECT_EQ(w.value()[0].p, Eigen::Vector3d(1, 0, 0.5));
  EXPECT_EQ(w.value()[0].hold_s, 2.0);
  EXPECT_EQ(w.value()[1].p, Eigen::Vector3d(0, -1, 0));
  EXPECT_EQ(w.value()[1].hold_s, 0.0);
}

TEST(Mission, RefusesBadFilesWithOneLineNamingTheEntry) {
  const std::pair<const char*, const char*> bad[] = {
      {"not json", "not JSON"},
      {"[]", "expected"},
      {R"({"waypoint": []})", "expected"},
      {R"({"waypoints": []})", "no waypoints"},
      {R"({"waypoints": [{"hold_s": 1}]})", "waypoint 0: \"p\""},
      {R"({"waypoints": [{"p": [1, 2], "hold_s": 1}]})", "waypoint 0: \"p\""},
      {R"({"waypoints": [{"p": [1, 2, 3], "hold_s": 1}, {"p": [1, "a", 3], "hold_s": 1}]})",
       "waypoint 1: \"p\""},
      {R"({"waypoints": [{"p": [1, 2, 1e999], "hold_s": 1}]})", "not JSON: number overflow"},
      {R"({"waypoints": [{"p": [1, 2, 3]}]})", "waypoint 0: \"hold_s\""},
      {R"({"waypoints": [{"p": [1, 2, 3], "hold_s": -1}]})", "waypoint 0: \"hold_s\""},
      {R"({"waypoints": [3]})", "waypoint 0: not an object"},
  };
  for (const auto& [text, expected] : bad) {
    auto w = client::parse_waypoints(text);
    ASSERT_FALSE(w) << text;
    EXPECT_NE(w.error().message.find(expected), std::string::npos)
        << text << " -> " << w.error().message;
    EXPECT_EQ(w.error().message.find('\n'), std::string::npos);
  }
  auto missing = client::load_waypoints("/nonexistent/mission.json");
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("/nonexistent/mission.json"), std::string::npos);
}

TEST(Mission, TrackerMovesOnAfterHoldingWithinReach) {
  // Ts = 0.5 s, hold 1 s: two steps after the first step within reach.
  client::MissionTracker m({{Eigen::Vector3d(1, 0, 0), 1.0}, {Eigen::Vector3d(0, 0, 0), 0.0}}, 0.1,
                           0.5);
  const Eigen::Vector3d far(0, 0, 0), near(0.95, 0, 0), at0(0.02, 0, 0);
  EXPECT_EQ(m.update(0, far), Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(m.update(1, near), Eigen::Vector3d(1, 0, 0));  // within reach from step 1
  EXPECT_EQ(m.update(2, far), Eigen::Vector3d(1, 0, 0));   // left: the hold starts over
  EXPECT_EQ(m.update(3, near), Eigen::Vector3d(1, 0, 0));  // within again from step 3
  EXPECT_EQ(m.update(4, near), Eigen::Vector3d(1, 0, 0));  // 0.5 s held
  EXPECT_EQ(m.update(5, near), Eigen::Vector3d(0, 0, 0));  // 1 s held: on to the next
  EXPECT_EQ(m.current(), 1);
  EXPECT_EQ(m.update(6, at0), Eigen::Vector3d(0, 0, 0));  // hold 0: reached at once
  EXPECT_EQ(m.update(7, far), Eigen::Vector3d(0, 0, 0));  // the last is held to the end
  EXPECT_EQ(m.reached_step(), (std::vector<int>{3, 6}));
}

TEST(Mission, FliesEveryWaypointInOrderAtTheErrorState) {
  auto ctl = Controller::open(testing::store_with_horizon(2), "walk");
  ASSERT_TRUE(ctl) << ctl.error().message;
  const index::Model model = ctl.value().mpc().problem().model;
  client::SimOptions o;
  o.steps = 1600;
  o.waypoints = {{Eigen::Vector3d(1, 0, 0), 1.0},
                 {Eigen::Vector3d(1, 1, 0), 1.0},
                 {Eigen::Vector3d(0, 1, 0.5), 1.0},
                 {Eigen::Vector3d(0, 0, 0), 1.0}};
  // The source sees the error state: position minus the step's reference.
  const auto inner = client::embedded_source(ctl.value(), index::LookupMode::kNearest);
  std::vector<index::StateVector> seen;
  const client::ControlSource recording = [&](const index::StateVector& x, double psi, int hint,
                                              double* ns) {
    seen.push_back(x);
    return inner(x, psi, hint, ns);
  };
  std::vector<client::SimStep> steps;
  std::vector<int> reached;
  ASSERT_TRUE(client::simulate(model, o, recording, &steps, &reached));
  ASSERT_EQ(seen.size(), steps.size());
  for (std::size_t k = 0; k < steps.size(); ++k) {
    index::StateVector e = steps[k].x;
    e.head<3>() -= steps[k].ref;
    ASSERT_LE((seen[k] - e).cwiseAbs().maxCoeff(), 1e-12) << "step " << k;
  }
  ASSERT_EQ(reached.size(), 4u);
  for (std::size_t i = 0; i < reached.size(); ++i) {
    ASSERT_GE(reached[i], 0) << "waypoint " << i;
    if (i > 0) {
      EXPECT_GT(reached[i], reached[i - 1]);
    }
    // Reached: within reach of its position at that step.
    EXPECT_LE((steps[reached[i]].x.head<3>() - o.waypoints[i].p).norm(), o.reach + 1e-12);
  }
  const client::SimSummary s = client::summarize(model, steps, 0.05, reached);
  EXPECT_EQ(s.outside_u, 0);
  EXPECT_EQ(s.unanswered, 0);
  EXPECT_EQ(s.reached_step, reached);
  EXPECT_LE(s.final_error, 0.05);  // settled at the last waypoint

  std::ostringstream csv;
  client::write_csv(csv, steps, /*with_ref=*/true);
  std::string header;
  std::getline(std::istringstream(csv.str()) >> std::ws, header);
  EXPECT_EQ(header,
            "step,t,x,y,z,vx,vy,vz,psi,region,v1,v2,v3,thrust,roll,pitch,lookup_ns,ref_x,ref_y,"
            "ref_z");
}

}  // namespace
}  // namespace flatmpc
