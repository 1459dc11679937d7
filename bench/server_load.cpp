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
#include <memory>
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

// What the soak's clients count, shared by their threads.
struct SoakCounts {
  std::atomic<long> http_ok{0}, frames_ok{0}, churns{0}, errors{0};
};

// One HTTP client of the soak until the deadline: 1 request in 50 a batch,
// 1 in 20 a bad body, 1 in 25 an unknown region, 1 in 101 a health check,
// the others a control query; each must get its own status.
void soak_http(int port, const std::vector<StateVector>& states, int k, int connections,
               Clock::time_point deadline, SoakCounts* n) {
  httplib::Client c("127.0.0.1", port);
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
      ++n->http_ok;
    } else {
      ++n->errors;
    }
  }
}

// One TCP client of the soak until the deadline: windows of 32 frames, the
// last with a NaN (answered bad request), the others answered in order.
void soak_tcp(int port, const std::vector<StateVector>& states, int k, Clock::time_point deadline,
              SoakCounts* n) {
  const int fd = tcp_connect(port);
  if (fd < 0) {
    ++n->errors;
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
      ++n->errors;
      break;
    }
    for (int j = 0; j < kWindow; ++j) {
      const auto want = j == kWindow - 1 ? flatmpc::api::FrameStatus::kBadRequest
                                         : flatmpc::api::FrameStatus::kOk;
      if (answers[j].id == static_cast<std::uint32_t>(round * kWindow + j) &&
          answers[j].status == want) {
        ++n->frames_ok;
      } else {
        ++n->errors;
      }
    }
  }
  ::close(fd);
}

// Connection churn until the deadline: connect, send half a frame, hang up.
void soak_churn(int port, Clock::time_point deadline, SoakCounts* n) {
  while (Clock::now() < deadline) {
    const int fd = tcp_connect(port);
    if (fd >= 0) {
      const std::uint8_t half[20] = {0x46, 0x4d, 0x50, 0x51};
      ::send(fd, half, sizeof half, MSG_NOSIGNAL);
      ::close(fd);
      ++n->churns;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

// The soak: mixed traffic of every kind for `seconds`, memory sampled.
int soak(flatmpc::server::Server& server, const std::vector<StateVector>& states, int connections,
         double seconds, const std::string& store) {
  SoakCounts n;
  const Clock::time_point deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                        std::chrono::duration<double>(seconds));
  std::vector<std::thread> th;
  for (int k = 0; k < connections; ++k) {
    th.emplace_back(
        [&, k] { soak_http(server.http_port(), states, k, connections, deadline, &n); });
    th.emplace_back([&, k] { soak_tcp(server.tcp_port(), states, k, deadline, &n); });
  }
  th.emplace_back([&] { soak_churn(server.tcp_port(), deadline, &n); });
  std::vector<std::pair<double, long>> samples;
  const auto t0 = Clock::now();
  samples.emplace_back(0.0, rss_kb());
  while (Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const double t = std::chrono::duration<double>(Clock::now() - t0).count();
    if (t >= 10.0 * static_cast<double>(samples.size())) {
      samples.emplace_back(t, rss_kb());
      std::fprintf(stderr, "soak %5.0f s: rss %ld kB, %ld HTTP, %ld frames, %ld errors\n", t,
                   samples.back().second, n.http_ok.load(), n.frames_ok.load(), n.errors.load());
    }
  }
  for (auto& t : th) t.join();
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
      store.c_str(), seconds, connections, n.http_ok.load(), n.frames_ok.load(), n.churns.load(),
      n.errors.load(), warm, samples.back().second, peak, series.c_str());
  return n.errors == 0 ? 0 : 1;
}

struct Options {
  std::string store = FLATMPC_DATA_DIR "/paper.fmpc";
  long requests = 20000;
  int connections = 4, http_threads = 0;
  double seconds = 3.0, soak_seconds = 0.0;
  std::string target_http, target_tcp;  // HOST:PORT of a server already running (e.g. nginx)
};

// 0, or the exit status of a bad command line (after saying why).
int parse_options(int argc, char** argv, Options* o) {
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--store")
      o->store = argv[i + 1];
    else if (k == "--requests")
      o->requests = std::stol(argv[i + 1]);
    else if (k == "--connections")
      o->connections = std::stoi(argv[i + 1]);
    else if (k == "--seconds")
      o->seconds = std::stod(argv[i + 1]);
    else if (k == "--soak")
      o->soak_seconds = std::stod(argv[i + 1]);
    else if (k == "--http-threads")
      o->http_threads = std::stoi(argv[i + 1]);
    else if (k == "--target-http")
      o->target_http = argv[i + 1];
    else if (k == "--target-tcp")
      o->target_tcp = argv[i + 1];
    else {
      std::fprintf(stderr, "server_load: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  if (o->target_http.empty() != o->target_tcp.empty() ||
      (!o->target_http.empty() && o->soak_seconds > 0)) {
    std::fprintf(stderr,
                 "server_load: --target-http and --target-tcp go together, without --soak\n");
    return 2;
  }
  return 0;
}

// The server under load: started here, or one already running (--target-*).
struct Target {
  std::unique_ptr<flatmpc::server::Server> in_process;
  std::string host = "127.0.0.1";
  int http_port = -1, tcp_port = -1;
};

// 0, or the exit status after saying what failed.
int open_target(const Options& o, Target* t) {
  if (o.target_http.empty()) {
    flatmpc::server::ServerOptions so;
    so.store_path = o.store;
    so.http.port = 0;
    so.tcp.port = 0;
    if (o.http_threads > 0) so.http_threads = o.http_threads;
    auto started = flatmpc::server::Server::start(so);
    if (!started) {
      std::fprintf(stderr, "server_load: %s\n", started.error().message.c_str());
      return 1;
    }
    t->in_process = std::move(started.value());
    t->http_port = t->in_process->http_port();
    t->tcp_port = t->in_process->tcp_port();
    return 0;
  }
  auto h = flatmpc::server::parse_endpoint(o.target_http);
  auto p = flatmpc::server::parse_endpoint(o.target_tcp);
  if (!h || !p || h.value().port <= 0 || p.value().port <= 0) {
    std::fprintf(stderr, "server_load: --target-http/--target-tcp: HOST:PORT with a port\n");
    return 2;
  }
  t->host = h.value().host;
  t->http_port = h.value().port;
  t->tcp_port = p.value().port;
  return 0;
}

// HTTP latency, one keep-alive connection: into *us (allocated by the caller).
void http_latency(const Target& t, const std::vector<StateVector>& states, const Options& o,
                  std::vector<double>* us, std::atomic<long>* errors) {
  httplib::Client c(t.host, t.http_port);
  c.set_tcp_nodelay(true);
  c.set_keep_alive(true);
  std::size_t n = 0;
  const auto deadline = Clock::now() + std::chrono::duration<double>(4 * o.seconds);
  for (long i = 0; i < o.requests && Clock::now() < deadline; ++i) {
    const std::string b = body(states[i % states.size()]);
    const auto t0 = Clock::now();
    auto r = c.Post("/v1/control", b, "application/json");
    const auto t1 = Clock::now();
    if (!r || r->status != 200) ++*errors;
    (*us)[n++] = std::chrono::duration<double, std::micro>(t1 - t0).count();
  }
  us->resize(n);
}

// Runs one(k, deadline) on o.connections threads for o.seconds; the sum of
// what they answered.
long on_connections(const Options& o, const std::function<long(int, Clock::time_point)>& one) {
  std::atomic<long> done{0};
  std::vector<std::thread> th;
  const Clock::time_point deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                        std::chrono::duration<double>(o.seconds));
  for (int k = 0; k < o.connections; ++k) th.emplace_back([&, k] { done += one(k, deadline); });
  for (auto& x : th) x.join();
  return done;
}

// HTTP throughput, C connections: requests answered in o.seconds.
long http_throughput(const Target& t, const std::vector<StateVector>& states, const Options& o,
                     std::atomic<long>* errors) {
  return on_connections(o, [&](int k, Clock::time_point deadline) {
    httplib::Client c(t.host, t.http_port);
    c.set_tcp_nodelay(true);
    c.set_keep_alive(true);
    long done = 0;
    for (long i = k; Clock::now() < deadline && i < 100 * o.requests; i += o.connections) {
      auto r = c.Post("/v1/control", body(states[i % states.size()]), "application/json");
      if (!r || r->status != 200) {
        ++*errors;
      } else {
        ++done;
      }
    }
    return done;
  });
}

// TCP round trip, one frame in flight: into *us (allocated by the caller).
void tcp_latency(const Target& t, const std::vector<StateVector>& states, const Options& o,
                 std::vector<double>* us, std::atomic<long>* errors) {
  const int fd = tcp_connect(t.tcp_port, t.host.c_str());
  std::size_t n = 0;
  const auto deadline = Clock::now() + std::chrono::duration<double>(4 * o.seconds);
  for (long i = 0; fd >= 0 && i < o.requests && Clock::now() < deadline; ++i) {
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
    if (!ok || flatmpc::api::decode_response(resp).id != f.id) ++*errors;
    (*us)[n++] = std::chrono::duration<double, std::micro>(t1 - t0).count();
  }
  if (fd >= 0) ::close(fd);
  us->resize(n);
}

// TCP throughput, C connections, kWindow frames in flight each: frames
// answered in o.seconds.
long tcp_throughput(const Target& t, const std::vector<StateVector>& states, const Options& o,
                    std::atomic<long>* errors) {
  return on_connections(o, [&](int k, Clock::time_point deadline) {
    const int fd = tcp_connect(t.tcp_port, t.host.c_str());
    if (fd < 0) {
      ++*errors;
      return 0L;
    }
    long done = 0;
    std::vector<flatmpc::api::ResponseFrame> answers;
    for (long round = 0; Clock::now() < deadline && round < o.requests; ++round) {
      const auto frame = [&](int j) {
        flatmpc::api::RequestFrame f;
        f.id = static_cast<std::uint32_t>(j);
        f.x = states[(k * 7919 + round * kWindow + j) % states.size()];
        return f;
      };
      if (!exchange_window(fd, frame, &answers)) {
        ++*errors;
        break;
      }
      done += kWindow;
    }
    ::close(fd);
    return done;
  });
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int bad = parse_options(argc, argv, &o); bad != 0) return bad;
  Target target;
  if (const int failed = open_target(o, &target); failed != 0) return failed;
  auto ctl = flatmpc::Controller::open(o.store, "rtree");
  if (!ctl) {
    std::fprintf(stderr, "server_load: %s\n", ctl.error().message.c_str());
    return 1;
  }
  const std::vector<StateVector> states = feasible_states(ctl.value(), 2000);
  if (o.soak_seconds > 0)
    return soak(*target.in_process, states, o.connections, o.soak_seconds, o.store);
  // The latency records are allocated and touched before the first memory
  // sample, so that the samples show the server's memory, not the client's.
  std::vector<double> http_us(static_cast<std::size_t>(o.requests), 0.0);
  std::vector<double> tcp_us(static_cast<std::size_t>(o.requests), 0.0);
  std::atomic<long> errors{0};
  const long rss_start = rss_kb();
  http_latency(target, states, o, &http_us, &errors);
  const long rss_http_latency = rss_kb();
  const long http_done = http_throughput(target, states, o, &errors);
  const long rss_http_throughput = rss_kb();
  tcp_latency(target, states, o, &tcp_us, &errors);
  const long rss_tcp_latency = rss_kb();
  const long tcp_done = tcp_throughput(target, states, o, &errors);
  const long rss_end = rss_kb();
  if (target.in_process) target.in_process->stop();
  const Percentiles h = percentiles(http_us), t = percentiles(tcp_us);
  // The server's memory is this process's only when the server runs in it.
  char rss[256] = "null";
  if (target.in_process)
    std::snprintf(rss, sizeof rss,
                  "{\"start\":%ld,\"after_http_latency\":%ld,\"after_http_throughput\":%ld,"
                  "\"after_tcp_latency\":%ld,\"end\":%ld}",
                  rss_start, rss_http_latency, rss_http_throughput, rss_tcp_latency, rss_end);
  const std::string where =
      target.in_process ? "in-process" : "http://" + o.target_http + " tcp://" + o.target_tcp;
  std::printf(
      "{\"store\":\"%s\",\"target\":\"%s\",\"http\":{\"requests\":%zu,\"p50_us\":%.1f,"
      "\"p99_us\":%.1f,\"max_us\":%.1f,\"throughput_rps\":%.0f,\"connections\":%d},"
      "\"tcp\":{\"frames\":%zu,\"p50_us\":%.1f,\"p99_us\":%.1f,\"max_us\":%.1f,"
      "\"throughput_fps\":%.0f,\"connections\":%d,\"in_flight\":32},"
      "\"errors\":%ld,\"rss_kb\":%s}\n",
      o.store.c_str(), where.c_str(), http_us.size(), h.p50, h.p99, h.max, http_done / o.seconds,
      o.connections, tcp_us.size(), t.p50, t.p99, t.max, tcp_done / o.seconds, o.connections,
      errors.load(), rss);
  return errors == 0 ? 0 : 1;
}
