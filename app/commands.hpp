// The subcommands of the flatmpc binary (SPEC section 3). Each returns the
// process exit code (cli_util.hpp) and prints errors as one line.
#pragma once

#include <cstddef>
#include <string>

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
  bool json = false;  // the summary as one JSON object (SPEC section 9)
};
int run_export(const ExportArgs& args);

struct EvalArgs {
  std::string store, config, x, mode = "strict", locator;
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

struct ServeArgs {
  std::string store;
  std::string http = "127.0.0.1:8080", tcp = "127.0.0.1:9090";
  int threads = 0;
  int max_connections = 256;
  int max_http_connections = 512;
  std::size_t max_body_bytes = 4u << 20;
  int read_timeout_s = 5, idle_timeout_s = 30;
  double batch_deadline_s = 2.0;
  std::string locator;
  bool log_requests = false;
  bool no_ui = false;
};
int run_serve(const ServeArgs& args);

struct QueryArgs {
  std::string server = "http://127.0.0.1:8080";
  std::string x, file, input;  // input: "-" reads stdin
  double psi = 0.0;
  double timeout_s = 2.0;
  bool json = false;
};
int run_query(const QueryArgs& args);

struct SimArgs {
  std::string store, server, fallback, config;
  std::string x0 = "1.2,-1.0,0.8,0,0,0";
  std::string out;  // CSV
  std::string locator = "walk", mode = "nearest";
  bool mode_given = false;  // --mode on the command line (not the default)
  int steps = 400;
  double psi0 = 0.0, yaw_rate = 0.0, disturbance = 0.0, noise = 0.0;
  unsigned long long seed = 1;
  double timeout_s = 0.5, settle = 0.05;
  bool json = false;
  std::string waypoints;  // mission file
  double reach = 0.05;
  double rate_hz = 0.0;  // 0: as fast as the source answers
};
int run_sim(const SimArgs& args);

}  // namespace flatmpc::app
