// `flatmpc query` (the ground station): asks a server for the control at one
// state (--x) or at many (--file F or '-' for stdin, one JSON query a line),
// over HTTP or TCP; prints for people (thrust, and roll and pitch in
// degrees) or, with --json, one JSON object a line: the server's answer
// body plus "latency_us".
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/client/client.hpp"

namespace flatmpc::app {
namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

struct Asked {
  index::Result<client::Reply> reply;
  double latency_us;
};

Asked ask(client::ControlClient& c, const api::ControlQuery& q) {
  const auto t0 = std::chrono::steady_clock::now();
  auto r = c.control(q);
  const double us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  return {std::move(r), us};
}

// Prints one answer; returns whether it was a control.
bool print(const Asked& a, bool json, std::ostream& out) {
  if (json) {
    nlohmann::ordered_json j;
    if (!a.reply) {
      j = api::error_to_json("client_error", a.reply.error().message);
    } else {
      j = api::answer_to_json(a.reply.value().status, a.reply.value().control);
    }
    j["latency_us"] = std::round(a.latency_us * 10) / 10;
    out << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << '\n';
    return a.reply && a.reply.value().status == index::EvalStatus::kOk;
  }
  char line[512];
  if (!a.reply) {
    std::snprintf(line, sizeof line, "error: %s\n", a.reply.error().message.c_str());
  } else if (a.reply.value().status != index::EvalStatus::kOk) {
    std::snprintf(line, sizeof line, "outside the feasible set (strict mode)   [%.0f us]\n",
                  a.latency_us);
  } else {
    const index::Control& c = a.reply.value().control;
    std::snprintf(line, sizeof line,
                  "region %d  v = (%.4f, %.4f, %.4f) m/s^2  thrust %.4f m/s^2  roll %.3f deg  "
                  "pitch %.3f deg  cost %.4g%s   [%.0f us]\n",
                  c.region, c.v(0), c.v(1), c.v(2), c.u.thrust, c.u.roll * kDeg, c.u.pitch * kDeg,
                  c.cost, c.fallback ? "  (nearest: fallback)" : "", a.latency_us);
  }
  out << line;
  return a.reply && a.reply.value().status == index::EvalStatus::kOk;
}

}  // namespace

int run_query(const QueryArgs& a) {
  const std::string cmd = "query";
  auto url = client::parse_server_url(a.server);
  if (!url) return fail(cmd, "--server: " + url.error().message, kExitUsage);
  const bool from_stream = !a.file.empty() || a.input == "-";
  if (!a.input.empty() && a.input != "-")
    return fail(cmd, "unexpected argument '" + a.input + "' (only '-' for stdin)", kExitUsage);
  if (from_stream == !a.x.empty())
    return fail(cmd, "give exactly one of --x, --file F or '-'", kExitUsage);
  if (!std::isfinite(a.psi)) return fail(cmd, "--psi must be finite", kExitUsage);
  client::ClientOptions options = a.client;
  options.connect_timeout_s = options.timeout_s;
  if (const index::Status s = options.is_valid(); !s)
    return fail(cmd, s.error().message, kExitUsage);
  auto c = client::make_client(url.value(), options);

  if (!from_stream) {
    std::string error;
    auto x = parse_state(a.x, &error);
    if (!x) return fail(cmd, "--x: " + error, kExitUsage);
    api::ControlQuery q;
    q.x = *x;
    q.psi = a.psi;
    const Asked asked = ask(*c, q);
    if (!asked.reply && !a.json) return fail(cmd, asked.reply.error().message);
    return print(asked, a.json, std::cout) ? kExitOk : kExitFailure;
  }
  std::ifstream file;
  if (!a.file.empty() && a.file != "-") {
    file.open(a.file);
    if (!file) return fail(cmd, a.file + ": cannot open");
  }
  std::istream& in = file.is_open() ? static_cast<std::istream&>(file) : std::cin;
  std::string line;
  long long asked = 0, failed = 0;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    ++asked;
    auto q = api::parse_control_query(line);
    if (!q) {
      ++failed;
      if (a.json) {
        std::cout << api::error_to_json(api::kBadRequest, q.error().message)
                         .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)
                  << '\n';
      } else {
        std::cout << "bad query: " << q.error().message << '\n';
      }
      continue;
    }
    failed += !print(ask(*c, q.value()), a.json, std::cout);
  }
  std::cout.flush();
  if (!a.json) std::fprintf(stderr, "%lld queries, %lld without a control\n", asked, failed);
  return failed == 0 ? kExitOk : kExitFailure;
}

}  // namespace flatmpc::app
