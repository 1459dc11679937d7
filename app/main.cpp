// The one flatmpc binary: subcommands of SPEC section 3.
#include <CLI/CLI.hpp>
#include <cmath>
#include <functional>
#include <iostream>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/codegen/worst_case.hpp"

namespace flatmpc::app {
namespace {

// Each subcommand's flags, bound to its arguments.

CLI::App* add_build(CLI::App& app, BuildArgs& a) {
  auto* cmd = app.add_subcommand(
      "build",
      "Solve the multi-parametric QP and write a region store (coverage certified).\n"
      "The config is the quadcopter's (data/paper.json), or \"problem\": \"mpqp\" or \"lti\"\n"
      "(SPEC section 13; data/ppopt_factory.json, data/mpt3_scalar.json): at most 16\n"
      "parameters, 64 variables and 512 constraint rows");
  cmd->add_option("--config", a.config, "Problem configuration (JSON)")->capture_default_str();
  cmd->add_option("--out", a.out, "Store file to write (atomically)")->capture_default_str();
  cmd->add_option("--threads", a.threads, "Worker threads (0: all cores)")->capture_default_str();
  cmd->add_flag("--allow-holes", a.allow_holes,
                "Write the store even when the coverage certificate finds feasible states\n"
                "in no region (the summary counts them; without it nothing is written)");
  return cmd;
}

CLI::App* add_verify(CLI::App& app, VerifyArgs& a) {
  auto* cmd = app.add_subcommand(
      "verify", "Check a store against the online QP; nonzero exit on any mismatch");
  cmd->add_option("--store", a.store, "Region store")->required();
  cmd->add_option("--samples", a.samples, "Number of random and near-boundary states")
      ->capture_default_str();
  cmd->add_flag("--coverage", a.coverage,
                "Certify coverage instead: points beyond every facet of every region are\n"
                "held by a region or infeasible; prints uncovered states as eval input lines");
  cmd->add_flag("--json", a.json, "With --coverage: print {\"coverage\": {...}} as JSON");
  cmd->add_option("--threads", a.threads, "Worker threads for --coverage (0: all cores)")
      ->capture_default_str();
  return cmd;
}

CLI::App* add_info(CLI::App& app, InfoArgs& a) {
  auto* cmd = app.add_subcommand("info", "Describe a store");
  cmd->add_option("--store", a.store, "Region store")->required();
  cmd->add_flag("--json", a.json, "Print the GET /v1/store object");
  return cmd;
}

CLI::App* add_export(CLI::App& app, ExportArgs& a) {
  auto* cmd = app.add_subcommand(
      "export",
      "Write the explicit law as self-contained C99 for a flight controller:\n"
      "DIR/flatmpc_controller.h and DIR/flatmpc_controller.c (docs/embedded.md)");
  cmd->add_option("--store", a.store, "Region store")->required();
  cmd->add_option("--out", a.out, "Output folder (created if missing)")->required();
  cmd->add_option("--precision", a.precision, "float (microcontrollers) | double")
      ->check(CLI::IsMember({"float", "double"}))
      ->capture_default_str();
  cmd->add_option("--flash-budget", a.flash_budget_kib,
                  "KiB of flash for the controller: the walk's exception table (faster worst "
                  "case) is included as far as it fits")
      ->check(CLI::Range(16, 1 << 20))
      ->capture_default_str();
  cmd->add_option("--max-instructions", a.max_instructions,
                  "The most instructions a query may take, as the stated bound counts them\n"
                  "(default " +
                      std::to_string(codegen::kMaxInstructions) +
                      "; 0: the loop limits' own bound): a query that would need\n"
                      "more is answered FMPC_OUTSIDE once it is spent, and the bound is this\n"
                      "(docs/embedded.md)")
      ->check(CLI::Range(0LL, 2000000000LL));
  cmd->add_flag(
      "--json", a.json,
      "Print {\"flash_bytes\", \"ram_bytes\", \"worst_case\": {\"instructions\", "
      "\"depth\", \"kkt_solves\"}, ...} (the bound over every state; with \"step_costs\", "
      "the instructions it counts for each step: docs/embedded.md)");
  return cmd;
}

CLI::App* add_eval(CLI::App& app, EvalArgs& a) {
  auto* cmd = app.add_subcommand(
      "eval",
      "Evaluate the control at a state. Without --x, read one JSON query per line on stdin\n"
      "({\"x\":[6],\"psi\":p,\"mode\":\"strict\"}) and write one JSON answer per line");
  cmd->add_option("--store", a.store, "Region store (explicit law)");
  cmd->add_option("--config", a.config,
                  "Problem configuration: solve online (locator online_qp, region -1)");
  cmd->add_option("--x", a.x, "State x,y,z,vx,vy,vz (m, m/s)");
  cmd->add_option("--theta", a.theta,
                  "Parameter t1,t2,... of an mpqp or lti store or config (SPEC section 13;\n"
                  "answers {\"region\", \"z\", \"cost\"}); for the quadcopter the same as --x.\n"
                  "Without it such a problem reads {\"theta\": [...]} lines on stdin");
  cmd->add_option("--psi", a.psi, "Yaw angle (rad)")->capture_default_str();
  cmd->add_option("--mode", a.mode, "strict | nearest")
      ->check(CLI::IsMember({"strict", "nearest"}))
      ->capture_default_str();
  cmd->add_option(
      "--locator", a.locator,
      "Point location with --store: grid (default), rtree, tree, walk (uses the query's\n"
      "hint), linear (the paper's sequential search: every region; alias sequential),\n"
      "first_hit (the same scan, stopping at the first region holding x);\n"
      "with --config: online_qp");
  return cmd;
}

CLI::App* add_serve(CLI::App& app, ServeArgs& a) {
  auto* cmd = app.add_subcommand(
      "serve",
      "Serve a store over HTTP (JSON) and binary TCP until SIGINT/SIGTERM; SIGHUP reloads\n"
      "the store (a bad file is refused and the old store keeps serving)");
  cmd->add_option("--store", a.options.store_path, "Region store")->required();
  cmd->add_option("--http", a.http, "HTTP listen address HOST:PORT (port 0: any; off)")
      ->capture_default_str();
  cmd->add_option("--tcp", a.tcp, "TCP listen address HOST:PORT (port 0: any; off)")
      ->capture_default_str();
  cmd->add_option("--threads", a.options.http_threads,
                  "HTTP threads, 0: one per core (asynchronous: idle and slow connections "
                  "hold none)")
      ->capture_default_str();
  cmd->add_option("--max-connections", a.options.max_tcp_connections,
                  "TCP connections served at once; more are closed at once")
      ->capture_default_str();
  cmd->add_option("--max-http-connections", a.options.max_http_connections,
                  "HTTP connections open at once (kept under the descriptor limit); at the "
                  "cap the longest idle one is closed for a new client")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  cmd->add_option("--max-body", a.options.max_body_bytes, "Largest HTTP body in bytes (else 413)")
      ->capture_default_str();
  cmd->add_option("--read-timeout", a.options.read_timeout_s,
                  "Seconds a request (HTTP) or frame (TCP) may take from its first byte, and "
                  "an answer to be taken")
      ->capture_default_str();
  cmd->add_option("--idle-timeout", a.options.idle_timeout_s,
                  "Seconds before a silent connection is closed")
      ->capture_default_str();
  cmd->add_option("--batch-deadline", a.options.batch_deadline_s,
                  "Seconds a /v1/control/batch may compute before it is answered 503")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-queued-batches", a.options.max_queued_batches,
                  "Batches held at once, running and waiting (slices alike, in a queue of\n"
                  "their own); more are answered 503 busy")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--locator", a.options.locator, "Cold locator (default: grid)");
  cmd->add_flag("--log-requests", a.options.log_requests,
                "Log every request (default: errors only)");
  cmd->add_flag("--no-ui", a.no_ui,
                "Do not serve the ground-station page at GET / (the API is unchanged)");
  return cmd;
}

CLI::App* add_query(CLI::App& app, QueryArgs& a) {
  auto* cmd = app.add_subcommand(
      "query",
      "Ask a server for the control (ground station): one state (--x) or one JSON query a\n"
      "line from --file F or '-' (stdin); thrust in m/s^2, roll and pitch in degrees");
  cmd->add_option("--server", a.server, "http://HOST:PORT or tcp://HOST:PORT")
      ->capture_default_str();
  cmd->add_option("--x", a.x, "State x,y,z,vx,vy,vz (m, m/s)");
  cmd->add_option("--psi", a.psi, "Yaw angle (rad)")->capture_default_str();
  cmd->add_option("--file", a.file, "File of JSON queries, one per line ('-' for stdin)");
  cmd->add_option("input", a.input, "'-': read JSON queries from stdin");
  cmd->add_option("--timeout", a.client.timeout_s,
                  "Seconds to wait for the server's answer (one deadline, resends included)")
      ->capture_default_str();
  cmd->add_option("--resend-after", a.client.resend_after_s,
                  "Seconds after which an unanswered query is sent again on a new connection\n"
                  "(answers are pure: behind the front it goes to another replica); 0: never")
      ->capture_default_str();
  cmd->add_flag("--json", a.json, "One JSON object a line (the answer body + latency_us)");
  return cmd;
}

CLI::App* add_sim(CLI::App& app, SimArgs& a) {
  auto* cmd = app.add_subcommand(
      "sim",
      "Fly the closed loop on the nonlinear model (the vehicle) from x0 with the control of an\n"
      "embedded store (--store), a server (--server), or a server backed by the store\n"
      "(--fallback embedded); write the CSV of SPEC section 3 and a summary");
  cmd->add_option("--store", a.store, "Region store: the embedded controller");
  cmd->add_option("--server", a.server, "tcp://HOST:PORT or http://HOST:PORT: a remote controller");
  cmd->add_option(
      "--fallback", a.fallback,
      "embedded: fly on with --store when the server fails (with --server and --store)");
  cmd->add_option("--x0", a.x0, "Initial state x,y,z,vx,vy,vz (m, m/s)")->capture_default_str();
  cmd->add_option("--steps", a.flight.steps, "Number of control steps of Ts")
      ->capture_default_str();
  cmd->add_option("--out", a.out, "CSV to write (atomically), one line per step");
  cmd->add_option("--psi0", a.flight.psi0, "Initial yaw angle (rad)")->capture_default_str();
  cmd->add_option("--yaw-rate", a.flight.yaw_rate, "Constant yaw rate (rad/s)")
      ->capture_default_str();
  cmd->add_option("--disturbance", a.flight.disturbance_std,
                  "Std of a random acceleration added each step (m/s^2)")
      ->capture_default_str();
  cmd->add_option("--noise", a.flight.noise_std,
                  "Std of the measurement noise on the state (m, m/s)")
      ->capture_default_str();
  cmd->add_option("--seed", a.flight.seed, "Seed of the disturbance and noise")
      ->capture_default_str();
  cmd->add_option("--locator", a.locator,
                  "Embedded controller: walk (from the last region), grid, rtree, tree, linear,\n"
                  "first_hit, or online_qp (solve the store's QP at every step)")
      ->capture_default_str();
  cmd->add_option("--mode", a.mode,
                  "strict (outside the feasible set: no control, hover) or nearest;\n"
                  "the TCP protocol is always strict (--mode nearest with tcp:// is refused)")
      ->capture_default_str()
      ->each([&a](const std::string&) { a.mode_given = true; });
  cmd->add_option("--config", a.config,
                  "The vehicle's model (Ts, g, Tmax, eps_max); default: the store's problem,\n"
                  "or data/paper.json with --server alone");
  cmd->add_option("--timeout", a.client.timeout_s,
                  "Seconds to wait for the server per step (one deadline, resends included)")
      ->capture_default_str();
  cmd->add_option("--resend-after", a.client.resend_after_s,
                  "Seconds after which an unanswered query is sent again on a new connection\n"
                  "(answers are pure: behind the front it goes to another replica); 0: never")
      ->capture_default_str();
  cmd->add_option("--settle", a.settle, "Distance to hover (max |x_i|) counted as settled")
      ->capture_default_str();
  cmd->add_flag("--json", a.json, "Print the summary as one JSON object");
  cmd->add_option("--waypoints", a.waypoints,
                  "Mission file {\"waypoints\": [{\"p\": [x, y, z], \"hold_s\": s}, ...]}: fly "
                  "to each in turn (the law at the error state; X bounds the error)");
  cmd->add_option("--reach", a.flight.reach, "Distance to a waypoint (m) that counts as there")
      ->capture_default_str();
  cmd->add_option("--rate", a.rate_hz,
                  "Steps a second of wall-clock time, as a vehicle flies (0: as fast as "
                  "possible)")
      ->capture_default_str();
  return cmd;
}

CLI::App* add_bench(CLI::App& app, BenchArgs& a) {
  auto* cmd = app.add_subcommand(
      "bench", "Benchmark point location against linear search and the online QP");
  cmd->add_option("--store", a.store, "Region store")->required();
  cmd->add_option("--queries", a.queries, "Number of queries per workload")->capture_default_str();
  cmd->add_option("--interleave", a.interleave,
                  "Methods take turns every K queries over the same states (0: one pass each)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_flag("--json", a.json, "Print one JSON object (SPEC section 8)");
  return cmd;
}

}  // namespace
}  // namespace flatmpc::app

int main(int argc, char** argv) {
  using namespace flatmpc::app;
  CLI::App app{
      "flatmpc: explicit MPC of a quadcopter via differential flatness.\n"
      "Builds the exact piecewise-affine MPC law, stores it compactly, and serves it."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "flatmpc 0.1.0");

  BuildArgs build_args;
  VerifyArgs verify_args;
  InfoArgs info_args;
  ExportArgs export_args;
  EvalArgs eval_args;
  ServeArgs serve_args;
  QueryArgs query_args;
  SimArgs sim_args;
  BenchArgs bench_args;
  // In the order --help lists them; each with what runs it.
  const std::vector<std::pair<CLI::App*, std::function<int()>>> commands = {
      {add_build(app, build_args), [&] { return run_build(build_args); }},
      {add_verify(app, verify_args), [&] { return run_verify(verify_args); }},
      {add_info(app, info_args), [&] { return run_info(info_args); }},
      {add_export(app, export_args), [&] { return run_export(export_args); }},
      {add_eval(app, eval_args), [&] { return run_eval(eval_args); }},
      {add_serve(app, serve_args), [&] { return run_serve(serve_args); }},
      {add_query(app, query_args), [&] { return run_query(query_args); }},
      {add_sim(app, sim_args), [&] { return run_sim(sim_args); }},
      {add_bench(app, bench_args), [&] { return run_bench(bench_args); }},
  };

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::Success& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "flatmpc: " << e.what() << " (see flatmpc --help)\n";
    return kExitUsage;
  }

  // A subcommand promises one line and an exit code for every failure; an
  // exception that escapes one anyway (a library's, out of memory) says so
  // in a line too, never terminate().
  try {
    for (const auto& [command, run] : commands) {
      if (*command) return run();
    }
  } catch (const std::exception& e) {
    std::cerr << "flatmpc: " << app.get_subcommands().front()->get_name()
              << ": internal error: " << e.what() << '\n';
    return 1;
  } catch (...) {
    std::cerr << "flatmpc: internal error (unknown exception)\n";
    return 1;
  }
  return kExitUsage;
}
