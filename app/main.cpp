// The one flatmpc binary: subcommands of SPEC section 3.
#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>
#include <string>

#include "cli_util.hpp"
#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace flatmpc::app;
  CLI::App app{
      "flatmpc: explicit MPC of a quadcopter via differential flatness.\n"
      "Builds the exact piecewise-affine MPC law, stores it compactly, and serves it."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "flatmpc 0.1.0");

  BuildArgs bu;
  InfoArgs in;
  VerifyArgs ve;

  auto* build =
      app.add_subcommand("build", "Solve the multi-parametric QP and write a region store");
  build->add_option("--config", bu.config, "Problem configuration (JSON)")->capture_default_str();
  build->add_option("--out", bu.out, "Store file to write (atomically)")->capture_default_str();
  build->add_option("--threads", bu.threads, "Worker threads (0: all cores)")
      ->capture_default_str();
  build->add_flag("--allow-holes", bu.allow_holes,
                  "Write the store even when the coverage certificate finds feasible states\n"
                  "in no region (the summary counts them; without it nothing is written)");

  auto* verify = app.add_subcommand(
      "verify", "Check a store against the online QP; nonzero exit on any mismatch");
  verify->add_option("--store", ve.store, "Region store")->required();
  verify->add_option("--samples", ve.samples, "Number of random and near-boundary states")
      ->capture_default_str();
  verify->add_flag("--coverage", ve.coverage,
                   "Certify coverage instead: points beyond every facet of every region are\n"
                   "held by a region or infeasible; prints uncovered states as eval input lines");
  verify->add_flag("--json", ve.json, "With --coverage: print {\"coverage\": {...}} as JSON");
  verify->add_option("--threads", ve.threads, "Worker threads for --coverage (0: all cores)")
      ->capture_default_str();

  auto* info = app.add_subcommand("info", "Describe a store");
  info->add_option("--store", in.store, "Region store")->required();
  info->add_flag("--json", in.json, "Print the GET /v1/store object");

  ExportArgs ex;
  auto* exp = app.add_subcommand(
      "export",
      "Write the explicit law as self-contained C99 for a flight controller:\n"
      "DIR/flatmpc_controller.h and DIR/flatmpc_controller.c (docs/embedded.md)");
  exp->add_option("--store", ex.store, "Region store")->required();
  exp->add_option("--out", ex.out, "Output folder (created if missing)")->required();
  exp->add_option("--precision", ex.precision, "float (microcontrollers) | double")
      ->check(CLI::IsMember({"float", "double"}))
      ->capture_default_str();
  exp->add_option("--flash-budget", ex.flash_budget_kib,
                  "KiB of flash for the controller: the walk's exception table (faster worst "
                  "case) is included as far as it fits")
      ->check(CLI::Range(16, 1 << 20))
      ->capture_default_str();
  exp->add_flag("--json", ex.json,
                "Print {\"flash_bytes\", \"ram_bytes\", \"worst_case\": {\"instructions\", "
                "\"depth\", \"kkt_solves\"}} (the bound over every state; docs/embedded.md)");

  EvalArgs ev;
  auto* eval = app.add_subcommand(
      "eval",
      "Evaluate the control at a state. Without --x, read one JSON query per line on stdin\n"
      "({\"x\":[6],\"psi\":p,\"mode\":\"strict\"}) and write one JSON answer per line");
  eval->add_option("--store", ev.store, "Region store (explicit law)");
  eval->add_option("--config", ev.config,
                   "Problem configuration: solve online (locator online_qp, region -1)");
  eval->add_option("--x", ev.x, "State x,y,z,vx,vy,vz (m, m/s)");
  eval->add_option("--psi", ev.psi, "Yaw angle (rad)")->capture_default_str();
  eval->add_option("--mode", ev.mode, "strict | nearest")
      ->check(CLI::IsMember({"strict", "nearest"}))
      ->capture_default_str();
  eval->add_option(
      "--locator", ev.locator,
      "Point location with --store: grid (default), rtree, tree, walk (uses the query's\n"
      "hint), linear (the paper's sequential search: every region; alias sequential),\n"
      "first_hit (the same scan, stopping at the first region holding x);\n"
      "with --config: online_qp");

  ServeArgs se;
  auto* serve = app.add_subcommand(
      "serve",
      "Serve a store over HTTP (JSON) and binary TCP until SIGINT/SIGTERM; SIGHUP reloads\n"
      "the store (a bad file is refused and the old store keeps serving)");
  serve->add_option("--store", se.store, "Region store")->required();
  serve->add_option("--http", se.http, "HTTP listen address HOST:PORT (port 0: any; off)")
      ->capture_default_str();
  serve->add_option("--tcp", se.tcp, "TCP listen address HOST:PORT (port 0: any; off)")
      ->capture_default_str();
  serve
      ->add_option("--threads", se.threads,
                   "HTTP threads, 0: one per core (asynchronous: idle and slow connections "
                   "hold none)")
      ->capture_default_str();
  serve
      ->add_option("--max-connections", se.max_connections,
                   "TCP connections served at once; more are closed at once")
      ->capture_default_str();
  serve
      ->add_option("--max-http-connections", se.max_http_connections,
                   "HTTP connections open at once (kept under the descriptor limit); at the "
                   "cap the longest idle one is closed for a new client")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  serve->add_option("--max-body", se.max_body_bytes, "Largest HTTP body in bytes (else 413)")
      ->capture_default_str();
  serve
      ->add_option("--read-timeout", se.read_timeout_s,
                   "Seconds a request (HTTP) or frame (TCP) may take from its first byte, and "
                   "an answer to be taken")
      ->capture_default_str();
  serve
      ->add_option("--idle-timeout", se.idle_timeout_s,
                   "Seconds before a silent connection is closed")
      ->capture_default_str();
  serve
      ->add_option("--batch-deadline", se.batch_deadline_s,
                   "Seconds a /v1/control/batch may compute before it is answered 503")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  serve->add_option("--locator", se.locator, "Cold locator (default: grid)");
  serve->add_flag("--log-requests", se.log_requests, "Log every request (default: errors only)");
  serve->add_flag("--no-ui", se.no_ui,
                  "Do not serve the ground-station page at GET / (the API is unchanged)");

  QueryArgs qu;
  auto* query = app.add_subcommand(
      "query",
      "Ask a server for the control (ground station): one state (--x) or one JSON query a\n"
      "line from --file F or '-' (stdin); thrust in m/s^2, roll and pitch in degrees");
  query->add_option("--server", qu.server, "http://HOST:PORT or tcp://HOST:PORT")
      ->capture_default_str();
  query->add_option("--x", qu.x, "State x,y,z,vx,vy,vz (m, m/s)");
  query->add_option("--psi", qu.psi, "Yaw angle (rad)")->capture_default_str();
  query->add_option("--file", qu.file, "File of JSON queries, one per line ('-' for stdin)");
  query->add_option("input", qu.input, "'-': read JSON queries from stdin");
  query->add_option("--timeout", qu.timeout_s, "Seconds to wait for the server")
      ->capture_default_str();
  query->add_flag("--json", qu.json, "One JSON object a line (the answer body + latency_us)");

  SimArgs si;
  auto* sim = app.add_subcommand(
      "sim",
      "Fly the closed loop on the nonlinear model (the vehicle) from x0 with the control of an\n"
      "embedded store (--store), a server (--server), or a server backed by the store\n"
      "(--fallback embedded); write the CSV of SPEC section 3 and a summary");
  sim->add_option("--store", si.store, "Region store: the embedded controller");
  sim->add_option("--server", si.server,
                  "tcp://HOST:PORT or http://HOST:PORT: a remote controller");
  sim->add_option(
      "--fallback", si.fallback,
      "embedded: fly on with --store when the server fails (with --server and --store)");
  sim->add_option("--x0", si.x0, "Initial state x,y,z,vx,vy,vz (m, m/s)")->capture_default_str();
  sim->add_option("--steps", si.steps, "Number of control steps of Ts")->capture_default_str();
  sim->add_option("--out", si.out, "CSV to write (atomically), one line per step");
  sim->add_option("--psi0", si.psi0, "Initial yaw angle (rad)")->capture_default_str();
  sim->add_option("--yaw-rate", si.yaw_rate, "Constant yaw rate (rad/s)")->capture_default_str();
  sim->add_option("--disturbance", si.disturbance,
                  "Std of a random acceleration added each step (m/s^2)")
      ->capture_default_str();
  sim->add_option("--noise", si.noise, "Std of the measurement noise on the state (m, m/s)")
      ->capture_default_str();
  sim->add_option("--seed", si.seed, "Seed of the disturbance and noise")->capture_default_str();
  sim->add_option("--locator", si.locator,
                  "Embedded controller: walk (from the last region), grid, rtree, tree, linear,\n"
                  "first_hit, or online_qp (solve the store's QP at every step)")
      ->capture_default_str();
  sim->add_option("--mode", si.mode,
                  "strict (outside the feasible set: no control, hover) or nearest;\n"
                  "the TCP protocol is always strict (--mode nearest with tcp:// is refused)")
      ->capture_default_str()
      ->each([&si](const std::string&) { si.mode_given = true; });
  sim->add_option("--config", si.config,
                  "The vehicle's model (Ts, g, Tmax, eps_max); default: the store's problem,\n"
                  "or data/paper.json with --server alone");
  sim->add_option("--timeout", si.timeout_s, "Seconds to wait for the server per step")
      ->capture_default_str();
  sim->add_option("--settle", si.settle, "Distance to hover (max |x_i|) counted as settled")
      ->capture_default_str();
  sim->add_flag("--json", si.json, "Print the summary as one JSON object");
  sim->add_option("--waypoints", si.waypoints,
                  "Mission file {\"waypoints\": [{\"p\": [x, y, z], \"hold_s\": s}, ...]}: fly "
                  "to each in turn (the law at the error state; X bounds the error)");
  sim->add_option("--reach", si.reach, "Distance to a waypoint (m) that counts as there")
      ->capture_default_str();
  sim->add_option("--rate", si.rate_hz,
                  "Steps a second of wall-clock time, as a vehicle flies (0: as fast as "
                  "possible)")
      ->capture_default_str();

  auto* bench = app.add_subcommand(
      "bench", "Benchmark point location against linear search and the online QP");
  BenchArgs be;
  bench->add_option("--store", be.store, "Region store")->required();
  bench->add_option("--queries", be.queries, "Number of queries per workload")
      ->capture_default_str();
  bench
      ->add_option("--interleave", be.interleave,
                   "Methods take turns every K queries over the same states (0: one pass each)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  bench->add_flag("--json", be.json, "Print one JSON object (SPEC section 8)");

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
    if (*eval) return run_eval(ev);
    if (*exp) return run_export(ex);
    if (*build) return run_build(bu);
    if (*verify) return run_verify(ve);
    if (*info) return run_info(in);
    if (*serve) return run_serve(se);
    if (*query) return run_query(qu);
    if (*sim) return run_sim(si);
    if (*bench) return run_bench(be);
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
