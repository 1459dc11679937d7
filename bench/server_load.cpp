// Load benchmark of the server (not a test): starts `flatmpc serve`'s server
// in-process on loopback with the given store, then measures
//   - HTTP POST /v1/control, one keep-alive connection: latency percentiles;
//   - HTTP throughput with C keep-alive connections for a fixed time;
//   - TCP frame round trip, one connection, one frame in flight: percentiles;
//   - TCP throughput with C connections, 32 frames in flight each;
// and the server's resident memory before and after. Every loop is bounded
// by a count and a time. Usage:
//   server_load [--store data/paper.fmpc] [--requests 20000] [--connections 4] [--seconds 3]
// With --target-http HOST:PORT --target-tcp HOST:PORT it loads a server that is
// already running (e.g. nginx in front of replicas, docs/scaling.md) instead,
// with the states of --store, and reports no memory.
// With --soak SECONDS it runs the soak instead (issue #7, not in CI): for
// SECONDS, C HTTP clients (controls, batches of 100, bad bodies, unknown
// regions, health), C TCP clients (pipelined windows with a bad frame in
// each) and one client that connects and hangs up, all at once, with the
// process's memory sampled every 10 s; every answer is checked.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "flatmpc/api/tcp_frame.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/server/server.hpp"

// After Eigen: <resolv.h>, which httplib pulls in, defines a macro _res.
#include <httplib.h>

namespace {

using Clock = std::chrono::steady_clock;
using flatmpc::StateVector;

long rss_kb() {
  std::ifstream in("/proc/self/status");
  std::string key;
  long value = 0;
  while (in >> key) {
    if (key == "VmRSS:") {
      in >> value;
      return value;
    }
    in.ignore(1 << 10, '\n');
  }
  return -1;
}

struct Percentiles {
  double p50 = 0, p99 = 0, max = 0;
};

Percentiles percentiles(std::vector<double> us) {
  std::sort(us.begin(), us.end());
  if (us.empty()) return {};
  return {us[us.size() / 2], us[static_cast<std::size_t>(0.99 * (us.size() - 1))], us.back()};
}

std::vector<StateVector> feasible_states(const flatmpc::Controller& c, int n) {
  std::mt19937_64 rng(99);
  Eigen::VectorXd lo, hi;
  c.mpc().problem().mpc.X.axis_bounds(&lo, &hi);
  std::vector<StateVector> out;
  flatmpc::Control ctl;
  for (int tries = 0; static_cast<int>(out.size()) < n && tries < 100 * n; ++tries) {
    StateVector x;
    for (int d = 0; d < 6; ++d) x(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
    if (c.evaluate(x, 0.0, &ctl) == flatmpc::EvalStatus::kOk) out.push_back(x);
  }
  return out;
}

std::string body(const StateVector& x) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "{\"x\":[%.17g,%.17g,%.17g,%.17g,%.17g,%.17g],\"psi\":0.1}", x(0),
                x(1), x(2), x(3), x(4), x(5));
  return buf;
}

int tcp_connect(int port, const char* host = "127.0.0.1") {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  inet_pton(AF_INET, host, &a.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return fd;
}

bool read_all(int fd, std::uint8_t* p, std::size_t n) {
  while (n > 0) {
    const ssize_t r = ::recv(fd, p, n, 0);
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

// One round trip of a window of kWindow pipelined frames on fd: request j
// is frame(j); the answers, in order, go to *answers. False when the
// connection failed.
constexpr int kWindow = 32;
bool exchange_window(int fd, const std::function<flatmpc::api::RequestFrame(int)>& frame,
                     std::vector<flatmpc::api::ResponseFrame>* answers) {
  std::uint8_t out[kWindow * flatmpc::api::kRequestBytes];
  std::uint8_t in[kWindow * flatmpc::api::kResponseBytes];
  for (int j = 0; j < kWindow; ++j) {
    const auto b = flatmpc::api::encode(frame(j));
    std::memcpy(out + j * b.size(), b.data(), b.size());
  }
  if (::send(fd, out, sizeof out, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof out) ||
      !read_all(fd, in, sizeof in))
    return false;
  answers->clear();
  for (int j = 0; j < kWindow; ++j)
    answers->push_back(flatmpc::api::decode_response(std::span<const std::uint8_t>(in).subspan(
        j * flatmpc::api::kResponseBytes, flatmpc::api::kResponseBytes)));
  return true;
}

// The soak: mixed traffic of every kind for `seconds`, memory sampled.
int soak(flatmpc::server::Server& server, const std::vector<StateVector>& states, int connections,
         double seconds, const std::string& store) {
  std::atomic<long> http_ok{0}, frames_ok{0}, churns{0}, errors{0};
  std::atomic<bool> done{false};
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
  std::vector<std::thread> th;
  for (int k = 0; k < connections; ++k) {
    th.emplace_back([&, k] {  // HTTP: 1 in 50 a batch, 1 in 20 a bad body, 1 in 25 a region
      httplib::Client c("127.0.0.1", server.http_port());
      c.set_tcp_nodelay(true);
      c.set_keep_alive(true);
      std::string batch = "{\"queries\":[";
      for (int j = 0; j < 100; ++j) {
        if (j > 0) batch += ',';
        batch += body(states[(k + j) % states.size()]);
      }
      batch += "]}";
      for (long i = k; Clock::now() < deadline; i += connections) {
        const int want = i % 50 == 0 ? 200 : i % 20 == 0 ? 400 : i % 25 == 0 ? 404 : 200;
        auto r = i % 50 == 0   ? c.Post("/v1/control/batch", batch, "application/json")
                 : i % 20 == 0 ? c.Post("/v1/control", "{\"x\":[1,2,", "application/json")
                 : i % 25 == 0 ? c.Get("/v1/regions/99999999")
                 : i % 101 == 0
                     ? c.Get("/healthz")
                     : c.Post("/v1/control", body(states[i % states.size()]), "application/json");
        if (r && r->status == want) {
          ++http_ok;
        } else {
          ++errors;
        }
      }
    });
    th.emplace_back([&, k] {  // TCP: windows of 32 frames, the last with a NaN
      const int fd = tcp_connect(server.tcp_port());
      if (fd < 0) {
        ++errors;
        return;
      }
      std::vector<flatmpc::api::ResponseFrame> answers;
      for (long round = 0; Clock::now() < deadline; ++round) {
        const auto frame = [&](int j) {
          flatmpc::api::RequestFrame f;
          f.id = static_cast<std::uint32_t>(round * kWindow + j);
          f.x = states[(k * 7919 + round * kWindow + j) % states.size()];
          if (j == kWindow - 1) f.psi = std::nan("");
          return f;
        };
        if (!exchange_window(fd, frame, &answers)) {
          ++errors;
          break;
        }
        for (int j = 0; j < kWindow; ++j) {
          const auto want = j == kWindow - 1 ? flatmpc::api::FrameStatus::kBadRequest
                                             : flatmpc::api::FrameStatus::kOk;
          if (answers[j].id == static_cast<std::uint32_t>(round * kWindow + j) &&
              answers[j].status == want) {
            ++frames_ok;
          } else {
            ++errors;
          }
        }
      }
      ::close(fd);
    });
  }
  th.emplace_back([&] {  // connection churn: connect, send half a frame, hang up
    while (Clock::now() < deadline) {
      const int fd = tcp_connect(server.tcp_port());
      if (fd >= 0) {
        const std::uint8_t half[20] = {0x46, 0x4d, 0x50, 0x51};
        ::send(fd, half, sizeof half, MSG_NOSIGNAL);
        ::close(fd);
        ++churns;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  });
  std::vector<std::pair<double, long>> samples;
  const auto t0 = Clock::now();
  samples.emplace_back(0.0, rss_kb());
  while (Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const double t = std::chrono::duration<double>(Clock::now() - t0).count();
    if (t >= 10.0 * static_cast<double>(samples.size())) {
      samples.emplace_back(t, rss_kb());
      std::fprintf(stderr, "soak %5.0f s: rss %ld kB, %ld HTTP, %ld frames, %ld errors\n", t,
                   samples.back().second, http_ok.load(), frames_ok.load(), errors.load());
    }
  }
  for (auto& t : th) t.join();
  done = true;
  samples.emplace_back(std::chrono::duration<double>(Clock::now() - t0).count(), rss_kb());
  server.stop();
  long peak = 0;
  std::string series;
  for (const auto& [t, kb] : samples) {
    peak = std::max(peak, kb);
    char item[64];
    std::snprintf(item, sizeof item, "%s[%.0f,%ld]", series.empty() ? "" : ",", t, kb);
    series += item;
  }
  // Growth after the warm-up: the first sample past 10 s against the last.
  const long warm = samples.size() > 2 ? samples[1].second : samples.front().second;
  std::printf(
      "{\"store\":\"%s\",\"soak_seconds\":%.0f,\"connections\":%d,\"http_answers\":%ld,"
      "\"tcp_frames\":%ld,\"connections_churned\":%ld,\"errors\":%ld,"
      "\"rss_kb\":{\"after_warmup\":%ld,\"end\":%ld,\"peak\":%ld,\"samples\":[%s]}}\n",
      store.c_str(), seconds, connections, http_ok.load(), frames_ok.load(), churns.load(),
      errors.load(), warm, samples.back().second, peak, series.c_str());
  return errors == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string store = FLATMPC_DATA_DIR "/paper.fmpc";
  long requests = 20000;
  int connections = 4, http_threads = 0;
  double seconds = 3.0, soak_seconds = 0.0;
  std::string target_http, target_tcp;  // HOST:PORT of a server already running (e.g. nginx)
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--store")
      store = argv[i + 1];
    else if (k == "--requests")
      requests = std::stol(argv[i + 1]);
    else if (k == "--connections")
      connections = std::stoi(argv[i + 1]);
    else if (k == "--seconds")
      seconds = std::stod(argv[i + 1]);
    else if (k == "--soak")
      soak_seconds = std::stod(argv[i + 1]);
    else if (k == "--http-threads")
      http_threads = std::stoi(argv[i + 1]);
    else if (k == "--target-http")
      target_http = argv[i + 1];
    else if (k == "--target-tcp")
      target_tcp = argv[i + 1];
    else {
      std::fprintf(stderr, "server_load: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  if (target_http.empty() != target_tcp.empty() || (!target_http.empty() && soak_seconds > 0)) {
    std::fprintf(stderr,
                 "server_load: --target-http and --target-tcp go together, without --soak\n");
    return 2;
  }
  // The server under load: started here, or one already running (--target-*).
  std::unique_ptr<flatmpc::server::Server> in_process;
  std::string host = "127.0.0.1";
  int http_port = -1, tcp_port = -1;
  if (target_http.empty()) {
    flatmpc::server::ServerOptions o;
    o.store_path = store;
    o.http.port = 0;
    o.tcp.port = 0;
    if (http_threads > 0) o.http_threads = http_threads;
    auto started = flatmpc::server::Server::start(o);
    if (!started) {
      std::fprintf(stderr, "server_load: %s\n", started.error().message.c_str());
      return 1;
    }
    in_process = std::move(started.value());
    http_port = in_process->http_port();
    tcp_port = in_process->tcp_port();
  } else {
    auto h = flatmpc::server::parse_endpoint(target_http);
    auto t = flatmpc::server::parse_endpoint(target_tcp);
    if (!h || !t || h.value().port <= 0 || t.value().port <= 0) {
      std::fprintf(stderr, "server_load: --target-http/--target-tcp: HOST:PORT with a port\n");
      return 2;
    }
    host = h.value().host;
    http_port = h.value().port;
    tcp_port = t.value().port;
  }
  auto ctl = flatmpc::Controller::open(store, "rtree");
  if (!ctl) {
    std::fprintf(stderr, "server_load: %s\n", ctl.error().message.c_str());
    return 1;
  }
  const std::vector<StateVector> states = feasible_states(ctl.value(), 2000);
  if (soak_seconds > 0) return soak(*in_process, states, connections, soak_seconds, store);
  // The latency records are allocated and touched before the first memory
  // sample, so that the samples show the server's memory, not the client's.
  std::vector<double> http_us(static_cast<std::size_t>(requests), 0.0);
  std::vector<double> tcp_us(static_cast<std::size_t>(requests), 0.0);
  std::size_t http_n = 0, tcp_n = 0;
  const long rss_start = rss_kb();
  long errors = 0;

  // HTTP latency, one keep-alive connection.
  {
    httplib::Client c(host, http_port);
    c.set_tcp_nodelay(true);
    c.set_keep_alive(true);
    const auto deadline = Clock::now() + std::chrono::duration<double>(4 * seconds);
    for (long i = 0; i < requests && Clock::now() < deadline; ++i) {
      const std::string b = body(states[i % states.size()]);
      const auto t0 = Clock::now();
      auto r = c.Post("/v1/control", b, "application/json");
      const auto t1 = Clock::now();
      if (!r || r->status != 200) ++errors;
      http_us[http_n++] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    }
  }
  const long rss_http_latency = rss_kb();
  // HTTP throughput, C connections.
  std::atomic<long> http_done{0};
  {
    std::vector<std::thread> th;
    const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
    for (int k = 0; k < connections; ++k) {
      th.emplace_back([&, k] {
        httplib::Client c(host, http_port);
        c.set_tcp_nodelay(true);
        c.set_keep_alive(true);
        for (long i = k; Clock::now() < deadline && i < 100 * requests; i += connections) {
          auto r = c.Post("/v1/control", body(states[i % states.size()]), "application/json");
          if (!r || r->status != 200) {
            ++errors;
          } else {
            ++http_done;
          }
        }
      });
    }
    for (auto& t : th) t.join();
  }
  const long rss_http_throughput = rss_kb();
  // TCP round trip, one frame in flight.
  {
    const int fd = tcp_connect(tcp_port, host.c_str());
    const auto deadline = Clock::now() + std::chrono::duration<double>(4 * seconds);
    for (long i = 0; fd >= 0 && i < requests && Clock::now() < deadline; ++i) {
      flatmpc::api::RequestFrame f;
      f.id = static_cast<std::uint32_t>(i);
      f.x = states[i % states.size()];
      const auto req = flatmpc::api::encode(f);
      std::uint8_t resp[flatmpc::api::kResponseBytes];
      const auto t0 = Clock::now();
      const bool ok =
          ::send(fd, req.data(), req.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(req.size()) &&
          read_all(fd, resp, sizeof resp);
      const auto t1 = Clock::now();
      if (!ok || flatmpc::api::decode_response(resp).id != f.id) ++errors;
      tcp_us[tcp_n++] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    }
    if (fd >= 0) ::close(fd);
  }
  const long rss_tcp_latency = rss_kb();
  // TCP throughput, C connections, 32 frames in flight each.
  std::atomic<long> tcp_done{0};
  {
    std::vector<std::thread> th;
    const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
    for (int k = 0; k < connections; ++k) {
      th.emplace_back([&, k] {
        const int fd = tcp_connect(tcp_port, host.c_str());
        if (fd < 0) {
          ++errors;
          return;
        }
        std::vector<flatmpc::api::ResponseFrame> answers;
        for (long round = 0; Clock::now() < deadline && round < requests; ++round) {
          const auto frame = [&](int j) {
            flatmpc::api::RequestFrame f;
            f.id = static_cast<std::uint32_t>(j);
            f.x = states[(k * 7919 + round * kWindow + j) % states.size()];
            return f;
          };
          if (!exchange_window(fd, frame, &answers)) {
            ++errors;
            break;
          }
          tcp_done += kWindow;
        }
        ::close(fd);
      });
    }
    for (auto& t : th) t.join();
  }
  const long rss_end = rss_kb();
  if (in_process) in_process->stop();
  http_us.resize(http_n);
  tcp_us.resize(tcp_n);
  const Percentiles h = percentiles(http_us), t = percentiles(tcp_us);
  // The server's memory is this process's only when the server runs in it.
  char rss[256] = "null";
  if (in_process)
    std::snprintf(rss, sizeof rss,
                  "{\"start\":%ld,\"after_http_latency\":%ld,\"after_http_throughput\":%ld,"
                  "\"after_tcp_latency\":%ld,\"end\":%ld}",
                  rss_start, rss_http_latency, rss_http_throughput, rss_tcp_latency, rss_end);
  const std::string target =
      in_process ? "in-process" : "http://" + target_http + " tcp://" + target_tcp;
  std::printf(
      "{\"store\":\"%s\",\"target\":\"%s\",\"http\":{\"requests\":%zu,\"p50_us\":%.1f,"
      "\"p99_us\":%.1f,\"max_us\":%.1f,\"throughput_rps\":%.0f,\"connections\":%d},"
      "\"tcp\":{\"frames\":%zu,\"p50_us\":%.1f,\"p99_us\":%.1f,\"max_us\":%.1f,"
      "\"throughput_fps\":%.0f,\"connections\":%d,\"in_flight\":32},"
      "\"errors\":%ld,\"rss_kb\":%s}\n",
      store.c_str(), target.c_str(), http_us.size(), h.p50, h.p99, h.max, http_done / seconds,
      connections, tcp_us.size(), t.p50, t.p99, t.max, tcp_done / seconds, connections, errors,
      rss);
  return errors == 0 ? 0 : 1;
}
