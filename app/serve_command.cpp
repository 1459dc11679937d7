// `flatmpc serve`: runs the server until SIGINT or SIGTERM (in-flight
// requests finish); SIGHUP reloads the store from the same path, and a bad
// new file is refused while the old store keeps serving.
#include <signal.h>

#include <cstdio>
#include <iostream>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/server/server.hpp"

namespace flatmpc::app {

int run_serve(const ServeArgs& a) {
  const std::string cmd = "serve";
  server::ServerOptions o = a.options;
  auto http = server::parse_endpoint(a.http);
  if (!http) return fail(cmd, "--http: " + http.error().message, kExitUsage);
  auto tcp = server::parse_endpoint(a.tcp);
  if (!tcp) return fail(cmd, "--tcp: " + tcp.error().message, kExitUsage);
  o.http = http.value();
  o.tcp = tcp.value();
  o.ui = !a.no_ui;

  // Signals are taken by sigwait() below, so every thread blocks them (the
  // mask is inherited by the server's threads). SIGPIPE is ignored: a
  // client gone mid-answer is an error on that socket only.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  signal(SIGPIPE, SIG_IGN);

  auto started = server::Server::start(o);
  if (!started) {
    const bool usage = started.error().code == index::ErrorCode::kInvalidArgument;
    return fail(cmd, started.error().message, usage ? kExitUsage : kExitFailure);
  }
  server::Server& s = *started.value();
  std::string where;
  if (s.http_port() >= 0) where += "http://" + o.http.host + ":" + std::to_string(s.http_port());
  if (s.tcp_port() >= 0) {
    where += where.empty() ? "" : ", ";
    where += "tcp://" + o.tcp.host + ":" + std::to_string(s.tcp_port());
  }
  std::printf("flatmpc serve: %s on %s (SIGHUP reloads, SIGINT/SIGTERM stop)\n",
              a.options.store_path.c_str(), where.c_str());
  std::fflush(stdout);
  for (;;) {
    int sig = 0;
    if (sigwait(&set, &sig) != 0) continue;
    if (sig == SIGHUP) {
      s.reload();
      continue;
    }
    break;
  }
  s.stop();
  const server::ServerStats st = s.stats();
  std::printf("flatmpc serve: stopped after %lld HTTP requests and %lld TCP frames\n",
              st.http_requests, st.tcp_frames);
  return kExitOk;
}

}  // namespace flatmpc::app
