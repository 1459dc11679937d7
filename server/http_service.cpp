#include "http_service.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <thread>

#include "flatmpc/api/store_json.hpp"
#include "http_transport.hpp"
#include "log.hpp"
#include "slice.hpp"
#include "ui_page.hpp"

namespace flatmpc::server {
namespace {

using nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

constexpr std::size_t kMaxBatch = 10000;
// The HTTP transport's lanes for long requests (ServerOptions::
// max_queued_batches bounds each).
constexpr int kBatchLane = 0, kSliceLane = 1;
constexpr const char* kJson = "application/json";

void send_json(HttpResponse& res, int status, const ordered_json& body) {
  res.status = status;
  res.body = body.dump(-1, ' ', false, ordered_json::error_handler_t::replace);
  res.content_type = kJson;
}

void send_error(HttpResponse& res, int status, const char* code, const std::string& message) {
  send_json(res, status, api::error_to_json(code, message));
}

// HTTP connections served at once: the option, but never so many that the
// TCP port could run out of descriptors (each connection holds one).
int connection_cap(const ServerOptions& o) {
  rlimit lim{};
  int cap = o.max_http_connections;
  if (::getrlimit(RLIMIT_NOFILE, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY) {
    const long long room = static_cast<long long>(lim.rlim_cur) - o.max_tcp_connections - 64;
    cap = static_cast<int>(std::min<long long>(cap, std::max<long long>(8, room)));
  }
  return cap;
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

  index::Status start() {
    const ServerOptions& o = state_.options();
    HttpLimits limits;
    limits.max_body_bytes = o.max_body_bytes;
    limits.request_timeout_s = o.read_timeout_s;
    limits.idle_timeout_s = o.idle_timeout_s;
    limits.write_timeout_s = o.read_timeout_s;
    limits.max_connections = connection_cap(o);
    limits.threads = o.http_threads > 0
                         ? o.http_threads
                         : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    // Batches and slices each in a lane of their own (issue 29, item 6): a
    // flood of one kind waits in its own queue, bounded, and the other goes on.
    limits.lanes = {{std::max(1, limits.threads), o.max_queued_batches},
                    {std::max(1, limits.threads), o.max_queued_batches}};
    HttpHandlers h;
    h.check_head = [this](const HttpRequest& req, HttpResponse* res) {
      return refuse_unbounded_body(req, *res);
    };
    h.handle = [this](const HttpRequest& req, HttpResponse* res) { route(req, *res); };
    // A batch may run up to its deadline (seconds), a slice a while: not on
    // a connection's thread.
    h.lane = [](const HttpRequest& req) {
      if (req.path == "/v1/control/batch" || req.path == "/v1/solve/batch") return kBatchLane;
      return req.path == "/v1/slice" ? kSliceLane : -1;
    };
    h.busy = [this, held = o.max_queued_batches](const HttpRequest& req, HttpResponse* res) {
      const bool batch = req.path == "/v1/control/batch" || req.path == "/v1/solve/batch";
      send_error(*res, 503, api::kBusy,
                 std::string("too many ") + (batch ? "batches" : "slices") +
                     " are waiting (at most " + std::to_string(held) + "); try again later");
      state_.metrics().count_http(batch ? req.path.c_str() : "/v1/slice", 503, 0.0);
    };
    h.protocol_error = [this](int status, const std::string& why, HttpResponse* res) {
      const char* code = status == 413 ? api::kPayloadTooLarge : api::kBadRequest;
      send_error(*res, status, code, why);
      state_.metrics().count_http("other", status, 0.0);
      log_event(LogLevel::kWarn, "http_refused", {{"status", status}, {"why", why}});
    };
    auto t = HttpTransport::start(o.http, limits, std::move(h));
    if (!t) return t.error();
    transport_ = std::move(t).value();
    return index::Ok{};
  }

  int port() const { return transport_ ? transport_->port() : -1; }

  void stop() {
    if (transport_) transport_->stop();
  }

  std::string too_large() const {
    return "body larger than " + std::to_string(state_.options().max_body_bytes) + " bytes";
  }

  // A refused request: its JSON error, counted and logged once.
  void refuse(const HttpRequest& req, HttpResponse& res, int status, const char* code,
              const std::string& message) {
    send_error(res, status, code, message);
    state_.metrics().count_http("other", status, 0.0);
    log_event(LogLevel::kWarn, "http_refused",
              {{"status", status}, {"method", req.method}, {"path", req.path}});
  }

  // After the headers, before any body byte (docs/hardening.md): refuses
  // framings whose size is not known up front (chunked, compressed, no
  // length) and a declared length above the limit; true when refused. A
  // Range header is ignored (allowed by RFC 9110): no answer is ever cut
  // into byte ranges.
  bool refuse_unbounded_body(const HttpRequest& req, HttpResponse& res) {
    if (req.header("Transfer-Encoding")) {
      refuse(req, res, 411, api::kBadRequest,
             "Transfer-Encoding is not accepted: send the body with a Content-Length");
      return true;
    }
    if (const std::string* e = req.header("Content-Encoding"); e && *e != "identity") {
      refuse(req, res, 415, api::kBadRequest, "Content-Encoding is not accepted: send plain JSON");
      return true;
    }
    const std::string* n = req.header("Content-Length");
    if (req.method != "POST") {
      if (n && *n != "0") {
        refuse(req, res, 400, api::kBadRequest, "a " + req.method + " takes no body");
        return true;
      }
      return false;
    }
    if (!n) {
      refuse(req, res, 411, api::kBadRequest, "a POST needs a Content-Length");
      return true;
    }
    const bool digits =
        !n->empty() && n->size() <= 19 &&
        std::all_of(n->begin(), n->end(), [](char c) { return c >= '0' && c <= '9'; });
    if (!digits) {
      refuse(req, res, 400, api::kBadRequest, "malformed Content-Length");
      return true;
    }
    if (std::stoull(*n) > state_.options().max_body_bytes) {
      refuse(req, res, 413, api::kPayloadTooLarge, too_large());
      return true;
    }
    return false;
  }

  void route(const HttpRequest& req, HttpResponse& res) {
    try {
      const bool get = req.method == "GET", post = req.method == "POST";
      const std::string& p = req.path;
      if (post && p == "/v1/control")
        return timed("/v1/control", req, res, [&] { control(req, res); });
      if (post && p == "/v1/control/batch")
        return timed("/v1/control/batch", req, res, [&] { batch(req, res); });
      if (post && p == "/v1/solve") return timed("/v1/solve", req, res, [&] { solve(req, res); });
      if (post && p == "/v1/solve/batch")
        return timed("/v1/solve/batch", req, res, [&] { solve_batch(req, res); });
      if (get && p == "/v1/store") {
        return timed("/v1/store", req, res, [&] {
          const auto snap = state_.current();
          send_json(res, 200,
                    snap->quadcopter() ? api::store_to_json(snap->cold->mpc())
                                       : api::store_to_json(*snap->solution));
        });
      }
      if (get && p.rfind("/v1/regions/", 0) == 0 && p.size() > 12 &&
          p.find('/', 12) == std::string::npos)
        return timed("/v1/regions/{id}", req, res, [&] { region(p.substr(12), res); });
      if (get && p == "/v1/vehicles")
        return timed("/v1/vehicles", req, res,
                     [&] { send_json(res, 200, state_.vehicles().to_json()); });
      if (get && p == "/v1/slice") return timed("/v1/slice", req, res, [&] { slice(req, res); });
      if (get && (p == "/" || p == "/ui.js") && state_.options().ui) {
        const bool page = p == "/";
        return timed(page ? "/" : "/ui.js", req, res, [&] {
          res.status = 200;
          res.content_type = page ? "text/html; charset=utf-8" : "text/javascript; charset=utf-8";
          res.body = page ? ground_station_page() : ground_station_script();
          res.headers = {{"Content-Security-Policy", ground_station_policy()},
                         {"X-Content-Type-Options", "nosniff"}};
        });
      }
      if (get && p == "/healthz")
        return timed("/healthz", req, res, [&] { send_json(res, 200, {{"status", "ok"}}); });
      if (get && p == "/metrics") {
        return timed("/metrics", req, res, [&] {
          const auto snap = state_.current();
          res.status = 200;
          res.body = state_.metrics().render(snap->regions(), snap->checksum, snap->bytes,
                                             snap->locator_name());
          res.content_type = "text/plain; version=0.0.4";
        });
      }
      refuse(req, res, 404, api::kNotFound,
             "no such endpoint: " + req.method + " " + req.path.substr(0, 200));
    } catch (const std::exception& e) {
      log_event(LogLevel::kError, "http_exception", {{"path", req.path}, {"what", e.what()}});
      send_error(res, 500, "internal_error", "internal error");
    }
  }

 private:
  template <typename F>
  void timed(const char* endpoint, const HttpRequest& req, HttpResponse& res, F&& f) {
    const auto start = Clock::now();
    f();
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    state_.metrics().count_http(endpoint, res.status, seconds);
    if (res.status >= 400 && res.status != 422) {
      log_event(LogLevel::kWarn, "http_bad_request",
                {{"endpoint", endpoint},
                 {"status", res.status},
                 {"remote", req.remote},
                 {"answer", res.body.substr(0, 200)}});
    } else if (state_.options().log_requests) {
      log_event(LogLevel::kInfo, "http_request",
                {{"endpoint", endpoint}, {"status", res.status}, {"us", seconds * 1e6}});
    }
  }

  // A quadcopter's endpoint asked of a store of another kind: 400, saying
  // where its answers are. True when it answered.
  bool refuse_other_kind(const Snapshot& snap, HttpResponse& res) {
    if (snap.quadcopter()) return false;
    send_error(res, 400, api::kBadRequest,
               std::string("this store is of kind ") +
                   index::to_string(snap.solution->problem().kind) +
                   ": POST /v1/solve {\"theta\": [...]} (SPEC section 13)");
    return true;
  }

  // POST /v1/solve {"theta": [...]}: z*(theta) of an mpqp or lti store; for
  // the quadcopter's store theta is x, answered as /v1/control.
  ordered_json solve_one(const Snapshot& snap, const nlohmann::json& body, int* status) {
    if (snap.quadcopter()) {
      auto theta = api::parse_solve_query(body, index::kStateDim);
      if (!theta) {
        *status = 400;
        return api::error_to_json(api::kBadRequest, theta.error().message);
      }
      Control c;
      const auto start = Clock::now();
      const EvalStatus s = snap.answer(index::StateVector(theta.value()), 0.0, LookupMode::kStrict,
                                       -1, Detail::kPlan, &c);
      state_.metrics().observe_lookup(std::chrono::duration<double>(Clock::now() - start).count());
      *status = status_for(s);
      return api::answer_to_json(s, c);
    }
    auto theta = api::parse_solve_query(body, snap.solution->num_parameters());
    if (!theta) {
      *status = 400;
      return api::error_to_json(api::kBadRequest, theta.error().message);
    }
    index::SolutionAnswer a;
    const auto start = Clock::now();
    const EvalStatus s = snap.solution->solve(theta.value(), &a);
    state_.metrics().observe_lookup(std::chrono::duration<double>(Clock::now() - start).count());
    *status = status_for(s);
    return api::solve_answer_to_json(s, a);
  }

  void solve(const HttpRequest& req, HttpResponse& res) {
    auto body = api::parse_json_body(req.body);
    if (!body) return send_error(res, 400, api::kBadRequest, body.error().message);
    const auto snap = state_.current();
    int status = 200;
    ordered_json answer = solve_one(*snap, body.value(), &status);
    send_json(res, status, answer);
  }

  // POST /v1/solve/batch {"queries": [{"theta": [...]}, ...]}: the limits,
  // the deadline and the answer of /v1/control/batch.
  void solve_batch(const HttpRequest& req, HttpResponse& res) {
    auto body = api::parse_json_body(req.body);
    if (!body) return send_error(res, 400, api::kBadRequest, body.error().message);
    const nlohmann::json& b = body.value();
    if (!b.is_object() || !b.contains("queries") || !b["queries"].is_array())
      return send_error(res, 400, api::kBadRequest, "queries: must be an array of queries");
    if (b["queries"].size() > kMaxBatch) {
      return send_error(res, 413, api::kPayloadTooLarge,
                        "queries: at most " + std::to_string(kMaxBatch) + " a request, got " +
                            std::to_string(b["queries"].size()));
    }
    const auto snap = state_.current();
    const nlohmann::json& queries = b["queries"];
    answer_batch(queries.size(), res, [&](std::size_t i) {
      int status = 200;
      return solve_one(*snap, queries[i], &status);
    });
  }

  // A batch's answers, answer(i) for each of its n items, as
  // {"results": [...]}. Bounded work per request: 10,000 nearest-mode
  // queries far outside X once took 43 s (and slowed every TCP vehicle
  // meanwhile). A batch that runs past the deadline is answered 503, its
  // results dropped.
  template <typename Answer>
  void answer_batch(std::size_t n, HttpResponse& res, Answer answer) {
    const auto deadline =
        Clock::now() + std::chrono::duration<double>(state_.options().batch_deadline_s);
    ordered_json results = ordered_json::array();
    for (std::size_t i = 0; i < n; ++i) {
      if ((i + 1) % 16 == 0 && Clock::now() > deadline) {
        log_event(LogLevel::kWarn, "http_batch_deadline", {{"queries", n}, {"answered", i}});
        return send_error(res, 503, api::kBusy,
                          "the batch took longer than " +
                              std::to_string(state_.options().batch_deadline_s) +
                              " s; send fewer queries");
      }
      results.push_back(answer(i));
    }
    send_json(res, 200, {{"results", std::move(results)}});
  }

  void control(const HttpRequest& req, HttpResponse& res) {
    auto q = api::parse_control_query(req.body);
    if (!q) return send_error(res, 400, api::kBadRequest, q.error().message);
    const auto snap = state_.current();
    if (refuse_other_kind(*snap, res)) return;
    Control c;
    const auto start = Clock::now();
    const EvalStatus s = snap->evaluate(q.value(), &c);
    state_.metrics().observe_lookup(std::chrono::duration<double>(Clock::now() - start).count());
    if (q.value().vehicle && s == EvalStatus::kOk)
      state_.vehicles().seen(*q.value().vehicle, q.value().x, c);
    send_json(res, status_for(s), api::answer_to_json(s, c));
  }

  // GET /v1/slice (docs/http.md): the regions on a grid of res x res states,
  // axes I and J swept over [lo, hi], the others at `at`; strict mode.
  void slice(const HttpRequest& req, HttpResponse& res) {
    const auto snap = state_.current();
    if (refuse_other_kind(*snap, res)) return;
    auto p = parse_slice(req.target, snap->cold->mpc());
    if (!p) return send_error(res, 400, api::kBadRequest, p.error().message);
    const SliceQuery& s = p.value();
    std::vector<int> ids(static_cast<std::size_t>(s.res) * s.res, -1);
    const index::Locator& walk = snap->walk->locator();
    int hint = -1;
    for (int r = 0; r < s.res; ++r) {
      for (int c = 0; c < s.res; ++c) {
        StateVector x = s.at;
        x(s.axes[0]) = s.lo[0] + (c + 0.5) * (s.hi[0] - s.lo[0]) / s.res;
        x(s.axes[1]) = s.lo[1] + (r + 0.5) * (s.hi[1] - s.lo[1]) / s.res;
        const int id = walk.locate(x, hint);
        ids[static_cast<std::size_t>(r) * s.res + c] = id;
        if (id >= 0) hint = id;
      }
    }
    send_json(res, 200, {{"res", s.res}, {"regions", std::move(ids)}});
  }

  void batch(const HttpRequest& req, HttpResponse& res) {
    auto queries = api::parse_batch_queries(req.body, kMaxBatch);
    if (!queries) {
      const bool too_many = queries.error().code == index::ErrorCode::kUnsupported;
      return send_error(res, too_many ? 413 : 400,
                        too_many ? api::kPayloadTooLarge : api::kBadRequest,
                        queries.error().message);
    }
    const auto snap = state_.current();
    if (refuse_other_kind(*snap, res)) return;
    const auto& items = queries.value();
    answer_batch(items.size(), res, [&](std::size_t i) -> ordered_json {
      const auto& q = items[i];
      if (!q) return api::error_to_json(api::kBadRequest, q.error().message);
      Control c;
      const auto start = Clock::now();
      const EvalStatus s = snap->evaluate(q.value(), &c);
      state_.metrics().observe_lookup(std::chrono::duration<double>(Clock::now() - start).count());
      return api::answer_to_json(s, c);
    });
  }

  void region(const std::string& text, HttpResponse& res) {
    const auto snap = state_.current();
    if (refuse_other_kind(*snap, res)) return;
    const long long n = snap->regions();
    long long id = -1;
    bool digits = !text.empty() && text.size() <= 12 &&
                  text.find_first_not_of("0123456789") == std::string::npos;
    if (digits) id = std::stoll(text);
    if (!digits || id >= n) {
      return send_error(
          res, 404, api::kNotFound,
          "no region '" + text.substr(0, 40) + "' (ids are 0.." + std::to_string(n - 1) + ")");
    }
    send_json(res, 200, api::region_to_json(snap->cold->mpc(), static_cast<int>(id)));
  }

  ServerState& state_;
  std::unique_ptr<HttpTransport> transport_;
};

index::Result<std::unique_ptr<HttpService>> HttpService::start(ServerState& state) {
  std::unique_ptr<HttpService> s(new HttpService);
  s->impl_ = std::make_unique<Impl>(state);
  if (auto started = s->impl_->start(); !started) return started.error();
  s->port_ = s->impl_->port();
  return s;
}

HttpService::~HttpService() {
  stop();
}

void HttpService::stop() {
  if (impl_) impl_->stop();
}

}  // namespace flatmpc::server
