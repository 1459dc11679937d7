#include "flatmpc/server/server.hpp"

#include <charconv>

#include "http_service.hpp"
#include "log.hpp"
#include "server_state.hpp"
#include "tcp_service.hpp"

namespace flatmpc::server {

index::Result<Endpoint> parse_endpoint(const std::string& text) {
  if (text == "off") return Endpoint{"", 0, false};
  const auto colon = text.rfind(':');
  auto bad = [&] {
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "'" + text + "' is not HOST:PORT (port 0-65535) or off");
  };
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size()) return bad();
  int port = -1;
  const char* first = text.data() + colon + 1;
  const char* last = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(first, last, port);
  if (ec != std::errc() || ptr != last || port < 0 || port > 65535) return bad();
  return Endpoint{text.substr(0, colon), port, true};
}

class Server::Impl {
 public:
  explicit Impl(const ServerOptions& o) : state(o) {}
  ServerState state;
  std::unique_ptr<HttpService> http;
  std::unique_ptr<TcpService> tcp;
  std::mutex reload_mutex;
  std::string path;
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Server::~Server() {
  stop();
}

index::Result<std::unique_ptr<Server>> Server::start(const ServerOptions& o) {
  if (o.http_threads < 0 || o.http_threads > 1024)
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "threads: must be 0 (one per core) .. 1024");
  if (o.max_http_connections < 1)
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "max HTTP connections: must be >= 1");
  if (o.max_tcp_connections < 1)
    return index::make_error(index::ErrorCode::kInvalidArgument, "max connections: must be >= 1");
  if (o.read_timeout_s < 1 || o.idle_timeout_s < 1)
    return index::make_error(index::ErrorCode::kInvalidArgument, "timeouts: must be >= 1 s");
  if (o.max_queued_batches < 1 || o.max_queued_batches > 100000)
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "max queued batches: must be 1 .. 100000");
  if (!(o.batch_deadline_s > 0))
    return index::make_error(index::ErrorCode::kInvalidArgument, "batch deadline: must be > 0 s");
  if (o.max_body_bytes < 1024)
    return index::make_error(index::ErrorCode::kInvalidArgument, "max body: must be >= 1024 bytes");
  if (!o.http.enabled && !o.tcp.enabled)
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "both endpoints are off: nothing to serve");
  auto impl = std::make_unique<Impl>(o);
  if (auto loaded = impl->state.load(o.store_path); !loaded) return loaded.error();
  impl->path = o.store_path;
  if (o.http.enabled) {
    auto http = HttpService::start(impl->state);
    if (!http) return http.error();
    impl->http = std::move(http).value();
  }
  if (o.tcp.enabled) {
    auto tcp = TcpService::start(impl->state);
    if (!tcp) return tcp.error();
    impl->tcp = std::move(tcp).value();
  }
  const auto snap = impl->state.current();
  log_event(LogLevel::kInfo, "started",
            {{"store", o.store_path},
             {"regions", snap->regions()},
             {"checksum", snap->checksum},
             {"locator", snap->locator_name()},
             {"http_port", impl->http ? impl->http->port() : -1},
             {"tcp_port", impl->tcp ? impl->tcp->port() : -1}});
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

int Server::http_port() const {
  return impl_->http ? impl_->http->port() : -1;
}
int Server::tcp_port() const {
  return impl_->tcp ? impl_->tcp->port() : -1;
}

index::Status Server::reload(const std::string& path) {
  std::lock_guard lock(impl_->reload_mutex);
  const std::string target = path.empty() ? impl_->path : path;
  auto loaded = impl_->state.load(target);
  impl_->state.metrics().count_reload(loaded.ok());
  if (!loaded) {
    log_event(LogLevel::kError, "reload_refused",
              {{"store", target}, {"error", loaded.error().message}, {"serving", impl_->path}});
    return loaded;
  }
  impl_->path = target;
  const auto snap = impl_->state.current();
  log_event(LogLevel::kInfo, "reloaded",
            {{"store", target}, {"regions", snap->regions()}, {"checksum", snap->checksum}});
  return loaded;
}

void Server::stop() {
  if (!impl_) return;
  if (impl_->http) impl_->http->stop();
  if (impl_->tcp) impl_->tcp->stop();
}

ServerStats Server::stats() const {
  Metrics& m = impl_->state.metrics();
  return {m.http_total(), m.tcp_frames_total(), m.tcp_refused(), m.reloads_ok(),
          m.reloads_failed()};
}

std::string Server::store_path() const {
  std::lock_guard lock(impl_->reload_mutex);
  return impl_->path;
}

}  // namespace flatmpc::server
