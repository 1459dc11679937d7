// The closed-loop simulator: model (1) with u = phi_psi(v) is the linear
// model x+ = A x + B v (to 1e-9); the paper's explicit controller (Np = 3)
// flies x0 = (1.2, -1.0, 0.8, 0, 0, 0) to within 0.05 of hover in 400 steps
// with inputs inside U, whether psi is constant or rotating; on the Np = 2
// store: the same flight over TCP and HTTP equals the embedded one; the
// online QP flies the same trajectory (the oracle); a server lost mid-flight
// stops the run or, with a fallback, hands over to the embedded store; the
// CSV has SPEC's columns.
#include "flatmpc/client/simulator.hpp"

#include <gtest/gtest.h>

#include <map>
#include <random>
#include <sstream>

#include "flatmpc/client/control_sources.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/flatness.hpp"
#include "server_fixture.hpp"
#include "store_fixture.hpp"

namespace flatmpc {
namespace {

client::SimOptions paper_start() {
  client::SimOptions o;
  o.x0 << 1.2, -1.0, 0.8, 0, 0, 0;
  return o;
}

// The walk over a store of the paper's problem with horizon Np. Most cases
// fly the Np = 2 store (1,523 regions, built in 0.3 s); the settling case
// needs the paper's Np = 3 (20,125 regions, minutes under the sanitizers).
const Controller& walk_over(int Np) {
  static std::map<int, Controller> controllers;
  auto it = controllers.find(Np);
  if (it == controllers.end()) {
    auto r = Controller::open(testing::store_with_horizon(Np), "walk");
    EXPECT_TRUE(r) << r.error().message;
    it = controllers.emplace(Np, std::move(r).value()).first;
  }
  return it->second;
}

const Controller& paper_walk() {
  return walk_over(2);
}

index::Problem problem_with_horizon(int Np) {
  index::Problem p = testing::paper_problem();
  p.mpc.Np = Np;
  return p;
}

double max_state_gap(const std::vector<client::SimStep>& a, const std::vector<client::SimStep>& b) {
  EXPECT_EQ(a.size(), b.size());
  double gap = 0.0;
  for (std::size_t k = 0; k < std::min(a.size(), b.size()); ++k)
    gap = std::max(gap, (a[k].x - b[k].x).cwiseAbs().maxCoeff());
  return gap;
}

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
#ifdef FLATMPC_SANITIZED_BUILD
  GTEST_SKIP() << "builds the 20,125-region store: minutes under the sanitizers; the Release "
                  "suite runs it, and every other case flies the same code on Np = 2";
#endif
  const index::Problem& p = testing::paper_problem();
  const auto source = client::embedded_source(walk_over(p.mpc.Np), LookupMode::kStrict);
  for (double yaw_rate : {0.0, 0.5}) {
    client::SimOptions o = paper_start();
    o.yaw_rate = yaw_rate;
    std::vector<client::SimStep> steps;
    ASSERT_TRUE(client::simulate(p.model, o, source, &steps));
    ASSERT_EQ(steps.size(), 400u);
    for (const auto& s : steps) {
      ASSERT_TRUE(s.answered) << s.step;
      ASSERT_TRUE(index::in_input_set(s.control.u, p.model, 1e-9)) << s.step;
      ASSERT_NEAR(s.psi, yaw_rate * s.t, 1e-12);
      // The applied attitude produces exactly the planned flat input.
      ASSERT_LE((index::h_psi(s.control.u, s.psi, p.model.g) - s.control.v).norm(), 1e-9);
    }
    const auto summary = client::summarize(p.model, steps);
    EXPECT_LE(summary.final_error, 0.05) << "yaw rate " << yaw_rate;
    EXPECT_GE(summary.settled_step, 0);
    EXPECT_EQ(summary.outside_u, 0);
    EXPECT_EQ(summary.unanswered, 0);
    EXPECT_GE(summary.regions_visited, 1);  // this start stays in the unconstrained region
    EXPECT_LE(summary.max_abs_roll, p.model.eps_max + 1e-9);
  }
}

TEST(Simulator, OnlineQpFliesTheSameTrajectory) {
  const index::Problem p = problem_with_horizon(2);
  auto qp = index::OnlineMpc::create(p);
  ASSERT_TRUE(qp);
  std::vector<client::SimStep> explicit_run, online_run;
  const client::SimOptions o = paper_start();
  ASSERT_TRUE(client::simulate(
      p.model, o, client::embedded_source(paper_walk(), LookupMode::kStrict), &explicit_run));
  ASSERT_TRUE(client::simulate(
      p.model, o, client::online_source(std::move(qp).value(), LookupMode::kStrict), &online_run));
  EXPECT_LE(max_state_gap(explicit_run, online_run), 1e-6);
  EXPECT_EQ(online_run[10].control.region, -1);
}

TEST(Simulator, NoiseAndDisturbanceAreSeeded) {
  const index::Problem& p = testing::paper_problem();
  const auto source = client::embedded_source(paper_walk(), LookupMode::kNearest);
  client::SimOptions o = paper_start();
  o.noise_std = 0.01;
  o.disturbance_std = 0.2;
  o.steps = 150;
  std::vector<client::SimStep> a, b, c;
  ASSERT_TRUE(client::simulate(p.model, o, source, &a));
  ASSERT_TRUE(client::simulate(p.model, o, source, &b));
  o.seed = 2;
  ASSERT_TRUE(client::simulate(p.model, o, source, &c));
  EXPECT_EQ(max_state_gap(a, b), 0.0);
  EXPECT_GT(max_state_gap(a, c), 1e-3);
  for (const auto& s : a) ASSERT_TRUE(index::in_input_set(s.control.u, p.model, 1e-9));
}

TEST(Simulator, OverTcpAndHttpEqualsEmbedded) {
  auto s = testing::start_server();  // the Np = 2 store, as paper_walk()
  ASSERT_TRUE(s);
  const index::Problem& p = testing::paper_problem();
  client::SimOptions o = paper_start();
  o.steps = 120;
  o.yaw_rate = 0.3;
  std::vector<client::SimStep> embedded;
  ASSERT_TRUE(client::simulate(
      p.model, o, client::embedded_source(paper_walk(), LookupMode::kStrict), &embedded));
  for (auto scheme : {client::ServerUrl::Scheme::kTcp, client::ServerUrl::Scheme::kHttp}) {
    client::ServerUrl url;
    url.scheme = scheme;
    url.host = "127.0.0.1";
    url.port = scheme == client::ServerUrl::Scheme::kTcp ? s->tcp_port() : s->http_port();
    auto c = client::make_client(url);
    std::vector<client::SimStep> remote;
    ASSERT_TRUE(
        client::simulate(p.model, o, client::remote_source(*c, LookupMode::kStrict), &remote));
    EXPECT_LE(max_state_gap(embedded, remote), 1e-12) << url.text();
    for (std::size_t k = 0; k < remote.size(); ++k)
      ASSERT_EQ(remote[k].control.region, embedded[k].control.region) << url.text() << " " << k;
  }
}

// A source that answers like the embedded store for n steps and then fails
// like a server that went away.
client::ControlSource dies_after(int n, int* calls) {
  auto inner = client::embedded_source(paper_walk(), LookupMode::kStrict);
  return [=](const StateVector& x, double psi, int hint, double* ns) -> client::SourceAnswer {
    if ((*calls)++ >= n) return index::make_error(index::ErrorCode::kIo, "tcp://x:1: gone");
    return inner(x, psi, hint, ns);
  };
}

TEST(Simulator, ServerGoneStopsOrFallsBack) {
  const index::Problem& p = testing::paper_problem();
  const client::SimOptions o = paper_start();
  int calls = 0;
  std::vector<client::SimStep> steps;
  const auto stopped = client::simulate(p.model, o, dies_after(50, &calls), &steps);
  ASSERT_FALSE(stopped);
  EXPECT_EQ(stopped.error().code, index::ErrorCode::kIo);
  EXPECT_EQ(steps.size(), 50u);  // the steps flown are kept

  calls = 0;
  int switches = 0;
  std::string reason;
  auto source = client::with_fallback(dies_after(50, &calls),
                                      client::embedded_source(paper_walk(), LookupMode::kStrict),
                                      [&](const index::Error& e) {
                                        ++switches;
                                        reason = e.message;
                                      });
  std::vector<client::SimStep> rescued, reference;
  ASSERT_TRUE(client::simulate(p.model, o, source, &rescued));
  ASSERT_TRUE(client::simulate(
      p.model, o, client::embedded_source(paper_walk(), LookupMode::kStrict), &reference));
  EXPECT_EQ(switches, 1);
  EXPECT_EQ(reason, "tcp://x:1: gone");
  EXPECT_EQ(calls, 51);  // the primary is not asked again after it failed
  EXPECT_LE(max_state_gap(rescued, reference), 1e-12);
}

TEST(Simulator, OutsideTheFeasibleSetHovers) {
  const index::Problem& p = testing::paper_problem();
  client::SimOptions o;
  o.x0 << 1.49, 0, 0, 1.0, 0, 0;  // heading out of X at 1 m/s: no feasible plan
  o.steps = 5;
  std::vector<client::SimStep> steps;
  ASSERT_TRUE(client::simulate(p.model, o,
                               client::embedded_source(paper_walk(), LookupMode::kStrict), &steps));
  ASSERT_FALSE(steps.front().answered);
  EXPECT_DOUBLE_EQ(steps.front().control.u.thrust, p.model.g);
  EXPECT_EQ(steps.front().control.region, -1);
  // Hover keeps the velocity: x moves by vx Ts.
  EXPECT_NEAR(steps[1].x(0), 1.49 + p.model.Ts, 1e-12);
  EXPECT_GT(client::summarize(p.model, steps).unanswered, 0);
}

TEST(Simulator, CsvHasTheSpecColumnsAndOneLinePerStep) {
  const index::Problem& p = testing::paper_problem();
  client::SimOptions o = paper_start();
  o.steps = 7;
  std::vector<client::SimStep> steps;
  ASSERT_TRUE(client::simulate(p.model, o,
                               client::embedded_source(paper_walk(), LookupMode::kStrict), &steps));
  std::ostringstream csv;
  client::write_csv(csv, steps);
  std::istringstream in(csv.str());
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "step,t,x,y,z,vx,vy,vz,psi,region,v1,v2,v3,thrust,roll,pitch,lookup_ns");
  int rows = 0;
  while (std::getline(in, line)) {
    std::vector<double> f;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) f.push_back(std::stod(cell));
    ASSERT_EQ(f.size(), 17u);
    const auto& s = steps[rows];
    EXPECT_EQ(f[0], rows);
    EXPECT_DOUBLE_EQ(f[1], s.t);
    for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(f[2 + i], s.x(i));  // %.17g round-trips
    EXPECT_EQ(f[9], s.control.region);
    EXPECT_DOUBLE_EQ(f[13], s.control.u.thrust);
    ++rows;
  }
  EXPECT_EQ(rows, 7);
}

}  // namespace
}  // namespace flatmpc
