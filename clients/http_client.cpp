// The HTTP client (cpp-httplib, keep-alive, TCP_NODELAY).
#include "attempts.hpp"
#include "flatmpc/client/answer_check.hpp"
#include "flatmpc/client/client.hpp"
#include "tcp_client.hpp"

// After Eigen: <resolv.h>, which httplib pulls in, defines a macro _res.
#include <httplib.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <thread>

namespace flatmpc::client {
namespace {

// Ends a request at its deadline from another thread: cpp-httplib's
// timeouts are per read, so a server sending a byte every 0.3 s kept a
// 2 s request going for 21 s. stop() is the one thread-safe call on a
// request in flight (it shuts the socket down).
class Deadline {
 public:
  explicit Deadline(httplib::Client& http) : http_(http), thread_([this] { watch(); }) {}
  ~Deadline() {
    {
      std::lock_guard lock(mutex_);
      quit_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  void arm(std::chrono::steady_clock::time_point at) {
    {
      std::lock_guard lock(mutex_);
      at_ = at;
      armed_ = true;
      fired_ = false;
    }
    wake_.notify_all();
  }
  // Disarms; true when it had fired (the request was cut).
  bool disarm() {
    std::lock_guard lock(mutex_);
    armed_ = false;
    return fired_;
  }

 private:
  void watch() {
    std::unique_lock lock(mutex_);
    while (!quit_) {
      if (!armed_) {
        wake_.wait(lock);
      } else if (wake_.wait_until(lock, at_) == std::cv_status::timeout && armed_ &&
                 std::chrono::steady_clock::now() >= at_) {
        fired_ = true;
        armed_ = false;
        http_.stop();
      }
    }
  }
  httplib::Client& http_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::chrono::steady_clock::time_point at_;
  bool armed_ = false, fired_ = false, quit_ = false;
  std::thread thread_;
};

class HttpClient final : public ControlClient {
 public:
  // The largest answer body read: a control answer with its whole plan is
  // under 2 KB; a server announcing 2 GiB once made `query` grow to 8.2 GB.
  static constexpr std::size_t kMaxAnswerBytes = 1u << 20;

  HttpClient(ServerUrl url, ClientOptions options)
      : url_(std::move(url)), http_(url_.host, url_.port), options_(options), deadline_(http_) {
    http_.set_tcp_nodelay(true);
    http_.set_keep_alive(true);
    const auto whole = [](double s) { return static_cast<time_t>(s); };
    const auto micros = [](double s) {
      return static_cast<time_t>((s - static_cast<double>(static_cast<time_t>(s))) * 1e6);
    };
    http_.set_connection_timeout(whole(options.connect_timeout_s),
                                 micros(options.connect_timeout_s));
    http_.set_read_timeout(whole(options.timeout_s), micros(options.timeout_s));
    http_.set_write_timeout(whole(options.timeout_s), micros(options.timeout_s));
  }
  std::string url() const override { return url_.text(); }

  index::Result<Reply> control(const api::ControlQuery& q) override {
    const std::string body =
        api::query_to_json(q).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    // One deadline for the whole answer; within it a broken or refused
    // connection is made again, and a query unanswered for resend_after_s
    // (the watchdog cuts it) or refused by a front with no replica to
    // answer (502, 503, 504) is sent again (the answer is pure).
    Attempts attempts(options_);
    Answer r;
    bool cut = false;
    while (attempts.next()) {
      deadline_.arm(attempts.attempt_deadline());
      r = post(body);
      cut = deadline_.disarm();
      if (r.too_large || (r.ok && r.status != 502 && r.status != 503 && r.status != 504)) break;
      if (!r.ok && r.error == httplib::Error::Connection) attempts.pause();
    }
    if (!r.ok) {
      const std::string what =
          (cut || r.error == httplib::Error::Read) && attempts.expired()
              ? "no answer within " + std::to_string(options_.timeout_s) + " s"
              : (r.too_large ? "an answer larger than " + std::to_string(kMaxAnswerBytes) + " bytes"
                             : why(r.error));
      return index::make_error(r.too_large ? index::ErrorCode::kCorrupt : index::ErrorCode::kIo,
                               url_.text() + ": " + what);
    }
    const nlohmann::json j = nlohmann::json::parse(r.body, nullptr, false);
    if (r.status == 422) {
      Reply reply;
      reply.status = index::EvalStatus::kOutsideFeasibleSet;
      return reply;
    }
    if (r.status != 200) {
      std::string message = "HTTP " + std::to_string(r.status);
      if (!j.is_discarded() && j.is_object() && j.contains("error") && j["error"].is_object() &&
          j["error"].contains("message") && j["error"]["message"].is_string())
        message += ": " + j["error"]["message"].get<std::string>();
      const auto code = r.status >= 400 && r.status < 500 ? index::ErrorCode::kInvalidArgument
                                                          : index::ErrorCode::kIo;
      return index::make_error(code, url_.text() + ": " + message);
    }
    if (j.is_discarded())
      return index::make_error(index::ErrorCode::kCorrupt, url_.text() + ": answer is not JSON");
    auto c = api::control_from_json(j);
    if (!c) return index::make_error(c.error().code, url_.text() + ": " + c.error().message);
    if (auto s = check_answer(c.value()); !s)
      return index::make_error(s.error().code, url_.text() + ": " + s.error().message);
    Reply reply;
    reply.control = std::move(c).value();
    return reply;
  }

 private:
  struct Answer {
    bool ok = false;
    httplib::Error error = httplib::Error::Success;
    bool too_large = false;  // the body (announced or sent) passed kMaxAnswerBytes
    int status = 0;
    std::string body;
  };

  // One POST /v1/control, its body read at most kMaxAnswerBytes long.
  Answer post(const std::string& body) {
    Answer a;
    httplib::Request req;
    req.method = "POST";
    req.path = "/v1/control";
    req.headers.emplace("Content-Type", "application/json");
    req.body = body;
    req.response_handler = [&](const httplib::Response& res) {
      const auto length = res.get_header_value("Content-Length");
      a.too_large = !length.empty() && std::strtoull(length.c_str(), nullptr, 10) > kMaxAnswerBytes;
      return !a.too_large;
    };
    req.content_receiver = [&](const char* data, size_t n, uint64_t, uint64_t) {
      if (a.body.size() + n > kMaxAnswerBytes) {
        a.too_large = true;
        return false;
      }
      a.body.append(data, n);
      return true;
    };
    httplib::Response res;
    a.ok = http_.send(req, res, a.error);
    a.status = res.status;
    return a;
  }

  std::string why(httplib::Error e) const {
    switch (e) {
      case httplib::Error::Connection:
        return "cannot connect (refused or unreachable)";
      case httplib::Error::ConnectionTimeout:
        return "connect timed out";
      case httplib::Error::Read:
        return "no answer within " + std::to_string(options_.timeout_s) + " s";
      case httplib::Error::Write:
        return "connection broken while sending";
      default:
        return httplib::to_string(e);
    }
  }

  ServerUrl url_;
  httplib::Client http_;
  ClientOptions options_;
  Deadline deadline_;  // after http_: it stops http_
};

}  // namespace

index::Status ClientOptions::is_valid() const {
  auto bad = [](const std::string& what) {
    return index::make_error(index::ErrorCode::kInvalidArgument, what);
  };
  if (!(timeout_s > 0) || !std::isfinite(timeout_s))
    return bad("the timeout must be a positive number of seconds");
  if (!(connect_timeout_s > 0) || !std::isfinite(connect_timeout_s))
    return bad("the connect timeout must be a positive number of seconds");
  if (!(resend_after_s >= 0) || !std::isfinite(resend_after_s))
    return bad("the resend delay (--resend-after) must be a number of seconds >= 0 (0: never)");
  if (reconnects < 0 || reconnects > 1000) return bad("reconnects must be between 0 and 1000");
  if (!(retry_pause_s >= 0) || !std::isfinite(retry_pause_s))
    return bad("the retry pause must be a number of seconds >= 0");
  return index::Ok{};
}

std::string ServerUrl::text() const {
  return std::string(scheme == Scheme::kTcp ? "tcp://" : "http://") + host + ":" +
         std::to_string(port);
}

index::Result<ServerUrl> parse_server_url(const std::string& url) {
  auto bad = [&] {
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "'" + url + "' is not http://HOST:PORT or tcp://HOST:PORT");
  };
  ServerUrl out;
  std::string rest;
  if (url.rfind("http://", 0) == 0) {
    rest = url.substr(7);
  } else if (url.rfind("tcp://", 0) == 0) {
    out.scheme = ServerUrl::Scheme::kTcp;
    rest = url.substr(6);
  } else {
    return bad();
  }
  if (!rest.empty() && rest.back() == '/') rest.pop_back();
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0) return bad();
  out.host = rest.substr(0, colon);
  const char* first = rest.data() + colon + 1;
  const char* last = rest.data() + rest.size();
  const auto [ptr, ec] = std::from_chars(first, last, out.port);
  if (ec != std::errc() || ptr != last || out.port < 1 || out.port > 65535) return bad();
  return out;
}

std::unique_ptr<ControlClient> make_client(const ServerUrl& url, const ClientOptions& options) {
  if (url.scheme == ServerUrl::Scheme::kTcp) return std::make_unique<TcpClient>(url, options);
  return std::make_unique<HttpClient>(url, options);
}

}  // namespace flatmpc::client
