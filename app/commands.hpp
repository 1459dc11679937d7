// The subcommands of the flatmpc binary (SPEC section 3). Each returns the
// process exit code (cli_util.hpp) and prints errors as one line.
#pragma once

#include <cstddef>
#include <string>

#include "flatmpc/client/client.hpp"
#include "flatmpc/client/simulator.hpp"
#include "flatmpc/server/server.hpp"

namespace flatmpc::app {

struct BuildArgs {
  std::string config = "data/paper.json";
  std::string out = "data/paper.fmpc";
  int threads = 0;
  bool allow_holes = false;  // write the store even when the certificate finds holes
};
int run_build(const BuildArgs& args);

struct InfoArgs {
  std::string store;
  bool json = false;
};
int run_info(const InfoArgs& args);

struct VerifyArgs {
  std::string store;
  long long samples = 10000;
  bool coverage = false;  // the facet certificate instead of sampling
  bool json = false;
  int threads = 0;
};
int run_verify(const VerifyArgs& args);

struct ExportArgs {
  std::string store, out;
  std::string precision = "float";
  int flash_budget_kib = 768;
  // A query's allowance (0: the loop limits' own bound; -1: not given, the
  // export's default).
  long long max_instructions = -1;
  bool json = false;  // the summary as one JSON object (SPEC section 9)
};
int run_export(const ExportArgs& args);

struct EvalArgs {
  std::string store, config, x, theta, mode = "strict", locator;
  double psi = 0.0;
};
int run_eval(const EvalArgs& args);

struct BenchArgs {
  std::string store;
  long long queries = 20000;
  long long interleave = 0;  // 0: one pass per method; K: methods take turns every K queries
  bool json = false;
};
int run_bench(const BenchArgs& args);
// bench on a store of kind mpqp or lti (bench_general.cpp).
int run_bench_general(const BenchArgs& args);

struct ServeArgs {
  // The flags fill the server's options directly; the listen addresses,
  // given as HOST:PORT, are parsed into them by run_serve.
  server::ServerOptions options;
  std::string http = "127.0.0.1:8080", tcp = "127.0.0.1:9090";
  bool no_ui = false;
};
int run_serve(const ServeArgs& args);

struct QueryArgs {
  std::string server = "http://127.0.0.1:8080";
  std::string x, file, input;  // input: "-" reads stdin
  double psi = 0.0;
  // --timeout (the whole answer's deadline, and the connect timeout) and
  // --resend-after fill it.
  client::ClientOptions client;
  bool json = false;
};
int run_query(const QueryArgs& args);

struct SimArgs {
  std::string store, server, fallback, config;
  std::string x0 = "1.2,-1.0,0.8,0,0,0";
  std::string out;  // CSV
  std::string locator = "walk", mode = "nearest";
  bool mode_given = false;  // --mode on the command line (not the default)
  // The flight: the flags fill it directly (steps, psi0, yaw rate,
  // disturbance, noise, seed, reach); x0 and the waypoints from --x0 and
  // --waypoints when the arguments are parsed.
  client::SimOptions flight;
  // --timeout (per step) and --resend-after; timeout_s 0.5 s by default.
  client::ClientOptions client = [] {
    client::ClientOptions o;
    o.timeout_s = 0.5;
    return o;
  }();
  double settle = 0.05;
  bool json = false;
  std::string waypoints;  // mission file
  double rate_hz = 0.0;   // 0: as fast as the source answers
};
int run_sim(const SimArgs& args);

}  // namespace flatmpc::app
