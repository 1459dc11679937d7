// `flatmpc sim` (the vehicle): flies the closed loop on the nonlinear model
// (1) with the control from an embedded store (--store; walk locator with
// the last region as hint, or any locator, or online_qp), from a server
// (--server tcp://|http://), or from a server backed by the store
// (--fallback embedded), hovering at the origin or flying a mission
// (--waypoints). Writes SPEC's CSV (--out) and a summary for people or, with
// --json, one JSON object.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/client/control_sources.hpp"
#include "flatmpc/index/atomic_file.hpp"
#include "flatmpc/partition/config.hpp"

namespace flatmpc::app {
namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;
constexpr const char* kDefaultVehicleConfig = "data/paper.json";

std::string vec(const index::StateVector& x) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "(%.4g, %.4g, %.4g, %.4g, %.4g, %.4g)", x(0), x(1), x(2), x(3),
                x(4), x(5));
  return buf;
}

std::string duration_ns(double ns) {
  char buf[32];
  if (ns < 1e4) {
    std::snprintf(buf, sizeof buf, "%.0f ns", ns);
  } else if (ns < 1e7) {
    std::snprintf(buf, sizeof buf, "%.1f us", ns / 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "%.1f ms", ns / 1e6);
  }
  return buf;
}

void print_summary(const SimArgs& a, const index::Model& m, const std::string& source,
                   const client::SimSummary& s, int fallback_step, bool complete) {
  std::printf("flown         %d of %d steps of %g s from x0 = %s, psi %g rad + %g rad/s\n", s.steps,
              a.flight.steps, m.Ts, a.x0.c_str(), a.flight.psi0, a.flight.yaw_rate);
  std::printf("controller    %s\n", source.c_str());
  if (fallback_step >= 0)
    std::printf("fallback      the server failed at step %d; the embedded store flew on\n",
                fallback_step);
  if (s.steps == 0) return;
  const char* target = a.waypoints.empty() ? "hover" : "hover at the last waypoint";
  std::printf("final state   %s, max |x_i - ref_i| = %.4g: ", vec(s.final_x).c_str(),
              s.final_error);
  if (s.settled_step >= 0) {
    std::printf("within %g of %s from step %d (t = %.1f s)\n", a.settle, target, s.settled_step,
                s.settled_step * m.Ts);
  } else {
    std::printf("not within %g of %s at the end\n", a.settle, target);
  }
  std::printf(
      "inputs        %s: thrust %.3f..%.3f m/s^2 (Tmax %.3f), |roll| <= %.2f deg, "
      "|pitch| <= %.2f deg (eps_max %.2f deg)\n",
      s.outside_u == 0 ? "all inside U" : (std::to_string(s.outside_u) + " OUTSIDE U").c_str(),
      s.thrust_min, s.thrust_max, m.Tmax, s.max_abs_roll * kDeg, s.max_abs_pitch * kDeg,
      m.eps_max * kDeg);
  std::printf("regions       %d visited; %d steps without a control (hover)\n", s.regions_visited,
              s.unanswered);
  std::printf("lookup        median %s, p99 %s, max %s (the source's time per step)\n",
              duration_ns(s.lookup_p50_ns).c_str(), duration_ns(s.lookup_p99_ns).c_str(),
              duration_ns(s.lookup_max_ns).c_str());
  for (std::size_t i = 0; i < s.reached_step.size(); ++i) {
    if (s.reached_step[i] >= 0) {
      std::printf("waypoint %-4zu reached at step %d (t = %.1f s)\n", i, s.reached_step[i],
                  s.reached_step[i] * m.Ts);
    } else {
      std::printf("waypoint %-4zu NOT reached\n", i);
    }
  }
  if (!a.out.empty()) std::printf("csv           %s (%d rows)\n", a.out.c_str(), s.steps);
  if (!complete) std::printf("stopped early: the control source failed\n");
}

void print_json(const SimArgs& a, const index::Model& m, const std::string& source,
                const client::SimSummary& s, int fallback_step, bool complete) {
  nlohmann::ordered_json j;
  j["steps"] = s.steps;
  j["steps_requested"] = a.flight.steps;
  j["complete"] = complete;
  j["Ts"] = m.Ts;
  j["source"] = source;
  j["fallback_step"] = fallback_step >= 0 ? nlohmann::json(fallback_step) : nlohmann::json();
  j["final_state"] = std::vector<double>(s.final_x.data(), s.final_x.data() + s.final_x.size());
  j["final_error"] = s.final_error;
  j["settle_tolerance"] = a.settle;
  j["settled_step"] = s.settled_step >= 0 ? nlohmann::json(s.settled_step) : nlohmann::json();
  j["inputs_in_U"] = s.outside_u == 0;
  j["outside_U"] = s.outside_u;
  j["thrust_range"] = {s.thrust_min, s.thrust_max};
  j["max_abs_roll"] = s.max_abs_roll;
  j["max_abs_pitch"] = s.max_abs_pitch;
  j["regions_visited"] = s.regions_visited;
  j["unanswered"] = s.unanswered;
  j["lookup_ns"] = {
      {"median", s.lookup_p50_ns}, {"p99", s.lookup_p99_ns}, {"max", s.lookup_max_ns}};
  if (!a.waypoints.empty()) {
    nlohmann::json reached = nlohmann::json::array();
    for (int r : s.reached_step) reached.push_back(r >= 0 ? nlohmann::json(r) : nlohmann::json());
    j["waypoints_reached_step"] = reached;
  }
  j["csv"] = a.out.empty() ? nlohmann::json() : nlohmann::json(a.out);
  std::cout << j.dump() << '\n';
}

// The flags that need nothing loaded: kExitOk, or the failure's exit code
// (its line printed).
int check_flags(const SimArgs& a) {
  const std::string cmd = "sim";
  if (a.store.empty() && a.server.empty())
    return fail(cmd, "give --store (embedded), --server (remote), or both", kExitUsage);
  if (!a.fallback.empty() && a.fallback != "embedded")
    return fail(cmd, "--fallback: the only fallback is 'embedded'", kExitUsage);
  if (!a.fallback.empty() && (a.store.empty() || a.server.empty()))
    return fail(cmd, "--fallback embedded needs both --server and --store", kExitUsage);
  if (a.fallback.empty() && !a.store.empty() && !a.server.empty())
    return fail(cmd,
                "--store and --server together need --fallback embedded (else say which one "
                "flies)",
                kExitUsage);
  if (const index::Status s = a.flight.is_valid(); !s)
    return fail(cmd, s.error().message, kExitUsage);
  if (!std::isfinite(a.settle) || a.settle < 0)
    return fail(cmd, "--settle must be a finite number >= 0", kExitUsage);
  if (!std::isfinite(a.rate_hz) || a.rate_hz < 0 || a.rate_hz > 1e6)
    return fail(cmd, "--rate must be between 0 (unpaced) and 1000000 steps a second", kExitUsage);
  if (const index::Status s = a.client.is_valid(); !s)
    return fail(cmd, s.error().message, kExitUsage);
  if (a.mode != "strict" && a.mode != "nearest")
    return fail(cmd, "--mode must be strict or nearest", kExitUsage);
  return kExitOk;
}

// What the flags say, parsed: nothing loaded or asked yet.
struct SimInputs {
  std::vector<client::Waypoint> waypoints;
  index::StateVector x0;
  std::optional<client::ServerUrl> url;
  index::LookupMode mode = index::LookupMode::kStrict;
};

// kExitOk with *in filled, or the failure's exit code (its line printed).
int parse_inputs(const SimArgs& a, SimInputs* in) {
  const std::string cmd = "sim";
  if (const int bad = check_flags(a); bad != kExitOk) return bad;
  if (!a.waypoints.empty()) {
    auto w = client::load_waypoints(a.waypoints);
    if (!w) return fail(cmd, "--waypoints: " + w.error().message, kExitUsage);
    in->waypoints = std::move(w).value();
  }
  std::string error;
  const auto x0 = parse_state(a.x0, &error);
  if (!x0) return fail(cmd, "--x0: " + error, kExitUsage);
  in->x0 = *x0;
  if (!a.server.empty()) {
    auto u = client::parse_server_url(a.server);
    if (!u) return fail(cmd, "--server: " + u.error().message, kExitUsage);
    in->url = u.value();
    if (a.mode_given && a.mode == "nearest" && in->url->scheme == client::ServerUrl::Scheme::kTcp)
      return fail(cmd,
                  "--mode nearest needs an http:// server: the TCP frame cannot carry the mode",
                  kExitUsage);
  }
  if (!a.out.empty()) {
    const auto folder = std::filesystem::path(a.out).parent_path();
    if (!folder.empty() && !std::filesystem::is_directory(folder))
      return fail(cmd, "--out: folder " + folder.string() + " does not exist");
  }
  if (a.locator != "online_qp" && !index::is_locator_name(a.locator)) {
    std::string list;
    for (const auto& n : Controller::locator_names()) list += n + ", ";
    return fail(cmd, "unknown locator '" + a.locator + "' (available: " + list + "online_qp)",
                kExitUsage);
  }
  if (a.store.empty() && a.locator != "walk")
    return fail(cmd, "--locator chooses the embedded controller: it needs --store", kExitUsage);
  in->mode = a.mode == "nearest" ? index::LookupMode::kNearest : index::LookupMode::kStrict;
  return kExitOk;
}

// The vehicle's model: the configuration if given, else the store's
// problem, else the paper's configuration file.
int vehicle_model(const SimArgs& a, const std::optional<Controller>& controller,
                  index::Model* model) {
  if (a.config.empty() && controller) {
    *model = controller->mpc().problem().model;
    return kExitOk;
  }
  const std::string path = a.config.empty() ? kDefaultVehicleConfig : a.config;
  auto p = partition::load_config(path);
  if (!p)
    return fail("sim", "the vehicle's model: " + p.error().message +
                           (a.config.empty() ? " (give --config or --store)" : ""));
  *model = p.value().model;
  return kExitOk;
}

// Where the controls come from: the embedded store, the server, or the
// server falling back to the store; and how the summary names it.
struct Flight {
  client::ControlSource source;
  std::string description;
  std::unique_ptr<client::ControlClient> remote_client;
  int steps_asked = 0;
  int fallback_step = -1;  // the step the server failed at, if it did
};

int make_sources(const SimArgs& a, const SimInputs& in, const std::optional<Controller>& controller,
                 const index::Model& model, Flight* f) {
  client::ControlSource embedded;
  if (controller) {
    if (a.locator == "online_qp") {
      auto qp = index::OnlineMpc::create(controller->mpc().problem());
      if (!qp) return fail("sim", qp.error().message);
      embedded = client::online_source(std::move(qp).value(), in.mode);
    } else {
      embedded = client::embedded_source(*controller, in.mode);
    }
    f->description = "embedded store " + a.store + " (" + std::to_string(controller->regions()) +
                     " regions, " + a.locator + ", " + a.mode + ")";
  }
  f->source = embedded;
  if (!in.url) return kExitOk;
  client::ClientOptions options = a.client;
  options.connect_timeout_s = options.timeout_s;
  f->remote_client = client::make_client(*in.url, options);
  const bool tcp = in.url->scheme == client::ServerUrl::Scheme::kTcp;
  // The binary protocol is strict (its frame has no mode): the default
  // nearest mode stays with the embedded fallback.
  client::ControlSource remote =
      client::remote_source(*f->remote_client, tcp ? index::LookupMode::kStrict : in.mode, &model);
  const std::string server_text =
      "server " + in.url->text() + (tcp ? " (binary protocol, strict)" : " (" + a.mode + ")");
  if (!controller) {
    f->source = remote;
    f->description = server_text;
    return kExitOk;
  }
  f->source = client::with_fallback(remote, embedded, [f, store = a.store](const index::Error& e) {
    f->fallback_step = f->steps_asked - 1;
    std::cerr << "flatmpc sim: step " << f->fallback_step << ": " << e.message
              << "; flying on with the embedded store " << store << '\n';
  });
  f->description = server_text + ", falling back to the " + f->description;
  return kExitOk;
}

// Writes the CSV (the steps flown, even when the source failed part-way)
// and the summary; the exit code says whether the flight did what it must.
int report(const SimArgs& a, const index::Model& model, const Flight& f,
           const std::vector<client::SimStep>& steps, const std::vector<int>& reached,
           const index::Status& flown, bool with_waypoints) {
  const std::string cmd = "sim";
  if (!a.out.empty()) {
    std::ostringstream csv;
    client::write_csv(csv, steps, with_waypoints);
    const index::Status written = index::write_file_atomically(a.out, csv.str());
    if (!written) return fail(cmd, written.error().message);
  }
  // Without waypoints reached is empty.
  const client::SimSummary summary = client::summarize(model, steps, a.settle, reached);
  if (a.json) {
    print_json(a, model, f.description, summary, f.fallback_step, static_cast<bool>(flown));
  } else {
    print_summary(a, model, f.description, summary, f.fallback_step, static_cast<bool>(flown));
  }
  std::cout.flush();
  if (!flown)
    return fail(cmd, "step " + std::to_string(steps.size()) + ": " + flown.error().message);
  if (summary.outside_u > 0)
    return fail(cmd, std::to_string(summary.outside_u) + " applied inputs outside U");
  for (std::size_t i = 0; i < summary.reached_step.size(); ++i) {
    if (summary.reached_step[i] < 0)
      return fail(cmd, "waypoint " + std::to_string(i) + " was not reached in " +
                           std::to_string(summary.steps) + " steps (give more --steps?)");
  }
  return kExitOk;
}

}  // namespace

int run_sim(const SimArgs& a) {
  // Arguments first: nothing is loaded or asked before they are all good.
  SimInputs in;
  if (const int bad = parse_inputs(a, &in); bad != kExitOk) return bad;
  std::optional<Controller> controller;  // the embedded one, when there is a store
  if (!a.store.empty()) {
    auto c = Controller::open(a.store, a.locator == "online_qp" ? "first_hit" : a.locator);
    if (!c) return fail("sim", c.error().message);
    controller.emplace(std::move(c).value());
  }
  index::Model model;
  if (const int bad = vehicle_model(a, controller, &model); bad != kExitOk) return bad;
  Flight flight;
  if (const int bad = make_sources(a, in, controller, model, &flight); bad != kExitOk) return bad;

  // With --rate, each step waits for its tick of wall-clock time.
  const auto start = std::chrono::steady_clock::now();
  client::ControlSource counted = [&](const index::StateVector& x, double psi, int hint,
                                      double* ns) {
    if (a.rate_hz > 0)
      std::this_thread::sleep_until(
          start + std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::duration<double>(flight.steps_asked / a.rate_hz)));
    ++flight.steps_asked;
    return flight.source(x, psi, hint, ns);
  };
  client::SimOptions o = a.flight;
  o.x0 = in.x0;
  o.waypoints = in.waypoints;
  std::vector<client::SimStep> steps;
  std::vector<int> reached;
  const index::Status flown = client::simulate(model, o, counted, &steps, &reached);
  return report(a, model, flight, steps, reached, flown, !in.waypoints.empty());
}

}  // namespace flatmpc::app
