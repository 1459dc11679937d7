// The HTTP client (cpp-httplib, keep-alive, TCP_NODELAY).
#include "flatmpc/client/answer_check.hpp"
#include "flatmpc/client/client.hpp"
#include "tcp_client.hpp"

// After Eigen: <resolv.h>, which httplib pulls in, defines a macro _res.
#include <httplib.h>

#include <charconv>

namespace flatmpc::client {
namespace {

class HttpClient final : public ControlClient {
 public:
  HttpClient(ServerUrl url, ClientOptions options)
      : url_(std::move(url)), http_(url_.host, url_.port), options_(options) {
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
    auto r = http_.Post("/v1/control", body, "application/json");
    // A broken keep-alive connection is retried; a timeout (Read) is not.
    for (int attempt = 0; !r && r.error() != httplib::Error::Read && attempt < options_.reconnects;
         ++attempt) {
      r = http_.Post("/v1/control", body, "application/json");
    }
    if (!r) return index::make_error(index::ErrorCode::kIo, url_.text() + ": " + why(r.error()));
    const nlohmann::json j = nlohmann::json::parse(r->body, nullptr, false);
    if (r->status == 422) {
      Reply reply;
      reply.status = index::EvalStatus::kOutsideFeasibleSet;
      return reply;
    }
    if (r->status != 200) {
      std::string message = "HTTP " + std::to_string(r->status);
      if (!j.is_discarded() && j.is_object() && j.contains("error") && j["error"].is_object() &&
          j["error"].contains("message") && j["error"]["message"].is_string())
        message += ": " + j["error"]["message"].get<std::string>();
      const auto code = r->status >= 400 && r->status < 500 ? index::ErrorCode::kInvalidArgument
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
};

}  // namespace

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
