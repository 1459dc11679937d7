#include "http_service.hpp"

#include <algorithm>

#include <httplib.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <atomic>
#include <charconv>
#include <chrono>
#include <filesystem>
#include <thread>

#include "flatmpc/api/store_json.hpp"
#include "log.hpp"

namespace flatmpc::server {
namespace {

using nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

constexpr std::size_t kMaxBatch = 10000;
constexpr const char* kJson = "application/json";

void send_json(httplib::Response& res, int status, const ordered_json& body) {
  res.status = status;
  res.set_content(body.dump(-1, ' ', false, ordered_json::error_handler_t::replace), kJson);
}

void send_error(httplib::Response& res, int status, const char* code, const std::string& message) {
  send_json(res, status, api::error_to_json(code, message));
}

int status_for(EvalStatus s) {
  switch (s) {
    case EvalStatus::kOk:
      return 200;
    case EvalStatus::kOutsideFeasibleSet:
      return 422;
    case EvalStatus::kInvalidInput:  // the parser refuses these first
      return 400;
    case EvalStatus::kFailed:
      return 500;
  }
  return 500;
}

}  // namespace

class HttpService::Impl {
 public:
  explicit Impl(ServerState& state) : state_(state) {}

  void routes() {
    const ServerOptions& o = state_.options();
    svr_.set_tcp_nodelay(true);  // else ~88 ms a keep-alive request (DEPENDENCIES.md)
    // httplib's default also sets SO_REUSEPORT, which lets a second server
    // bind the same port and share its traffic; a busy port must fail.
    svr_.set_socket_options([](socket_t sock) {
      const int one = 1;
      ::setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    });
    svr_.set_keep_alive_max_count(1 << 30);
    svr_.set_keep_alive_timeout(o.idle_timeout_s);
    svr_.set_read_timeout(o.read_timeout_s, 0);
    svr_.set_write_timeout(o.read_timeout_s, 0);
    svr_.set_payload_max_length(o.max_body_bytes);
    const int threads = o.http_threads;
    svr_.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };

    svr_.Post("/v1/control", [this](const httplib::Request& req, httplib::Response& res) {
      timed("/v1/control", req, res, [&] { control(req, res); });
    });
    svr_.Post("/v1/control/batch", [this](const httplib::Request& req, httplib::Response& res) {
      timed("/v1/control/batch", req, res, [&] { batch(req, res); });
    });
    svr_.Get("/v1/store", [this](const httplib::Request& req, httplib::Response& res) {
      timed("/v1/store", req, res, [&] {
        const auto snap = state_.current();
        ordered_json body = api::store_to_json(snap->cold.mpc());
        send_json(res, 200, body);
      });
    });
    svr_.Get(R"(/v1/regions/([^/]+))", [this](const httplib::Request& req, httplib::Response& res) {
      timed("/v1/regions/{id}", req, res, [&] { region(req, res); });
    });
    svr_.Get("/healthz", [this](const httplib::Request& req, httplib::Response& res) {
      timed("/healthz", req, res, [&] { send_json(res, 200, {{"status", "ok"}}); });
    });
    svr_.Get("/metrics", [this](const httplib::Request& req, httplib::Response& res) {
      timed("/metrics", req, res, [&] {
        const auto snap = state_.current();
        res.status = 200;
        res.set_content(state_.metrics().render(static_cast<long long>(snap->cold.regions()),
                                                snap->checksum, snap->bytes),
                        "text/plain; version=0.0.4");
      });
    });
    // Refused before any body is read (docs/hardening.md): framings whose
    // size httplib's body limit does not bound (chunked, compressed, no
    // length) and a declared length above the limit.
    svr_.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      return refuse_unbounded_body(req, res) ? httplib::Server::HandlerResponse::Handled
                                             : httplib::Server::HandlerResponse::Unhandled;
    });
    // Answers httplib makes itself (unknown path or method, oversized or
    // malformed request) get the JSON error body too.
    svr_.set_error_handler([this](const httplib::Request& req, httplib::Response& res) {
      if (!res.body.empty()) return;
      const char* code = res.status == 404   ? api::kNotFound
                         : res.status == 413 ? api::kPayloadTooLarge
                                             : api::kBadRequest;
      refuse(req, res, res.status, code,
             res.status == 404   ? "no such endpoint: " + req.method + " " + req.path
             : res.status == 413 ? too_large()
                                 : "malformed request");
    });
    svr_.set_exception_handler(
        [](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
          std::string what = "unknown";
          try {
            if (ep) std::rethrow_exception(ep);
          } catch (const std::exception& e) {
            what = e.what();
          } catch (...) {
          }
          log_event(LogLevel::kError, "http_exception", {{"path", req.path}, {"what", what}});
          send_error(res, 500, "internal_error", "internal error");
        });
  }

  std::string too_large() const {
    return "body larger than " + std::to_string(state_.options().max_body_bytes) + " bytes";
  }

  // A refused request: its JSON error, counted and logged once.
  void refuse(const httplib::Request& req, httplib::Response& res, int status, const char* code,
              const std::string& message) {
    send_error(res, status, code, message);
    state_.metrics().count_http("other", status, 0.0);
    log_event(LogLevel::kWarn, "http_refused",
              {{"status", status}, {"method", req.method}, {"path", req.path}});
  }

  // Before any body is read (docs/hardening.md): refuses framings whose
  // size httplib's body limit does not bound (chunked, compressed, no
  // length) and a declared length above the limit; true when refused.
  bool refuse_unbounded_body(const httplib::Request& req, httplib::Response& res) {
    // A Range header is ignored (allowed by RFC 9110): httplib parsed it
    // into req.ranges and would cut any answer into multipart byte ranges
    // (4,000 ranges made /metrics 44 MB). The request object is httplib's
    // own, non-const one, passed here as const.
    const_cast<httplib::Request&>(req).ranges.clear();
    auto closing = [&](int status, const char* code, const std::string& message) {
      refuse(req, res, status, code, message);
      res.set_header("Connection", "close");
      return true;
    };
    if (req.has_header("Transfer-Encoding"))
      return closing(411, api::kBadRequest,
                     "Transfer-Encoding is not accepted: send the body with a Content-Length");
    if (req.has_header("Content-Encoding") &&
        req.get_header_value("Content-Encoding") != "identity")
      return closing(415, api::kBadRequest, "Content-Encoding is not accepted: send plain JSON");
    if (req.method != "POST") return false;
    if (!req.has_header("Content-Length"))
      return closing(411, api::kBadRequest, "a POST needs a Content-Length");
    const std::string n = req.get_header_value("Content-Length");
    const bool digits = !n.empty() && n.size() <= 19 && std::all_of(n.begin(), n.end(), [](char c) {
      return c >= '0' && c <= '9';
    });
    if (!digits) return closing(400, api::kBadRequest, "malformed Content-Length");
    if (std::stoull(n) > state_.options().max_body_bytes)
      return closing(413, api::kPayloadTooLarge, too_large());
    return false;
  }

  index::Result<int> bind(const Endpoint& e) {
    int port = e.port;
    if (port == 0) {
      port = svr_.bind_to_any_port(e.host.c_str());
      if (port < 0) return index::make_error(index::ErrorCode::kIo, "cannot bind http " + e.host);
    } else if (!svr_.bind_to_port(e.host.c_str(), port)) {
      return index::make_error(index::ErrorCode::kIo, "cannot bind http " + e.host + ":" +
                                                          std::to_string(port) +
                                                          " (in use, or not a local address?)");
    }
    port_ = port;
    listening_ = true;
    thread_ = std::thread([this] {
      svr_.listen_after_bind();
      listening_ = false;
    });
    // httplib's stop() does nothing until listen_after_bind() has marked the
    // server running, so a stop right after start would leave the listener
    // blocked in accept() for good: return only once it runs (bounded).
    for (int i = 0; i < 5000 && listening_ && !svr_.is_running(); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    return port;
  }

  void stop() {
    if (stopped_) return;
    stopped_ = true;
    svr_.stop();
    end_idle_connections();
    if (thread_.joinable()) thread_.join();
  }

 private:
  template <typename F>
  void timed(const char* endpoint, const httplib::Request& req, httplib::Response& res, F&& f) {
    const auto start = Clock::now();
    f();
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    state_.metrics().count_http(endpoint, res.status, seconds);
    if (res.status >= 400 && res.status != 422) {
      log_event(LogLevel::kWarn, "http_bad_request",
                {{"endpoint", endpoint},
                 {"status", res.status},
                 {"remote", req.remote_addr},
                 {"answer", res.body.substr(0, 200)}});
    } else if (state_.options().log_requests) {
      log_event(LogLevel::kInfo, "http_request",
                {{"endpoint", endpoint}, {"status", res.status}, {"us", seconds * 1e6}});
    }
  }

  void control(const httplib::Request& req, httplib::Response& res) {
    auto q = api::parse_control_query(req.body);
    if (!q) return send_error(res, 400, api::kBadRequest, q.error().message);
    const auto snap = state_.current();
    Control c;
    const auto start = Clock::now();
    const EvalStatus s = snap->evaluate(q.value(), &c);
    state_.metrics().observe_lookup(std::chrono::duration<double>(Clock::now() - start).count());
    send_json(res, status_for(s), api::answer_to_json(s, c));
  }

  void batch(const httplib::Request& req, httplib::Response& res) {
    auto queries = api::parse_batch_queries(req.body, kMaxBatch);
    if (!queries) {
      const bool too_many = queries.error().code == index::ErrorCode::kUnsupported;
      return send_error(res, too_many ? 413 : 400,
                        too_many ? api::kPayloadTooLarge : api::kBadRequest,
                        queries.error().message);
    }
    const auto snap = state_.current();
    ordered_json results = ordered_json::array();
    // Bounded work per request: 10,000 nearest-mode queries far outside X
    // once took 43 s (and slowed every TCP vehicle meanwhile). A batch that
    // runs past the deadline is answered 503, its results dropped.
    const auto deadline =
        Clock::now() + std::chrono::duration<double>(state_.options().batch_deadline_s);
    std::size_t done = 0;
    for (const auto& q : queries.value()) {
      if (++done % 16 == 0 && Clock::now() > deadline) {
        log_event(LogLevel::kWarn, "http_batch_deadline",
                  {{"queries", queries.value().size()}, {"answered", done - 1}});
        return send_error(res, 503, api::kBusy,
                          "the batch took longer than " +
                              std::to_string(state_.options().batch_deadline_s) +
                              " s; send fewer queries");
      }
      if (!q) {
        results.push_back(api::error_to_json(api::kBadRequest, q.error().message));
        continue;
      }
      Control c;
      const auto start = Clock::now();
      const EvalStatus s = snap->evaluate(q.value(), &c);
      state_.metrics().observe_lookup(std::chrono::duration<double>(Clock::now() - start).count());
      results.push_back(api::answer_to_json(s, c));
    }
    send_json(res, 200, {{"results", std::move(results)}});
  }

  void region(const httplib::Request& req, httplib::Response& res) {
    const std::string text = req.matches[1];
    const auto snap = state_.current();
    const long long n = static_cast<long long>(snap->cold.regions());
    long long id = -1;
    bool digits = !text.empty() && text.size() <= 12 &&
                  text.find_first_not_of("0123456789") == std::string::npos;
    if (digits) id = std::stoll(text);
    if (!digits || id >= n) {
      return send_error(
          res, 404, api::kNotFound,
          "no region '" + text.substr(0, 40) + "' (ids are 0.." + std::to_string(n - 1) + ")");
    }
    send_json(res, 200, api::region_to_json(snap->cold.mpc(), static_cast<int>(id)));
  }

  // cpp-httplib 0.11 keeps an idle keep-alive connection open until its
  // timeout even after stop(), and its worker pool waits for it. Shutting
  // down the reading side of this server's accepted sockets (found in
  // /proc/self/fd by their local port) ends those waits at once; a request
  // already read still gets its answer written.
  void end_idle_connections() const {
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator("/proc/self/fd", ec)) {
      int fd = -1;
      const std::string name = entry.path().filename().string();
      if (std::from_chars(name.data(), name.data() + name.size(), fd).ec != std::errc()) continue;
      sockaddr_storage addr{};
      socklen_t len = sizeof addr;
      if (::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) continue;
      int port = -1;
      if (addr.ss_family == AF_INET) port = ntohs(reinterpret_cast<sockaddr_in*>(&addr)->sin_port);
      if (addr.ss_family == AF_INET6)
        port = ntohs(reinterpret_cast<sockaddr_in6*>(&addr)->sin6_port);
      sockaddr_storage peer{};
      socklen_t peer_len = sizeof peer;
      const bool connected = ::getpeername(fd, reinterpret_cast<sockaddr*>(&peer), &peer_len) == 0;
      if (port == port_ && connected) ::shutdown(fd, SHUT_RD);
    }
  }

  ServerState& state_;
  httplib::Server svr_;
  int port_ = -1;
  std::thread thread_;
  std::atomic<bool> listening_{false};  // the listener thread has not returned
  bool stopped_ = false;
};

index::Result<std::unique_ptr<HttpService>> HttpService::start(ServerState& state) {
  std::unique_ptr<HttpService> s(new HttpService);
  s->impl_ = std::make_unique<Impl>(state);
  s->impl_->routes();
  auto port = s->impl_->bind(state.options().http);
  if (!port) return port.error();
  s->port_ = port.value();
  return s;
}

HttpService::~HttpService() {
  stop();
}

void HttpService::stop() {
  if (impl_) impl_->stop();
}

}  // namespace flatmpc::server
