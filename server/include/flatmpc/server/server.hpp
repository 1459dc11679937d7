// The control server (SPEC sections 4 and 5): HTTP/JSON for ground stations
// and a binary TCP protocol for vehicles, answering from one loaded store
// shared read-only by every worker thread. A new store can be swapped in
// atomically (reload); a bad one is refused and the old one keeps serving.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "flatmpc/index/status.hpp"

namespace flatmpc::server {

struct Endpoint {
  std::string host = "127.0.0.1";
  int port = 0;  // 0: any free port (see Server::http_port())
  bool enabled = true;
};

// "HOST:PORT" (or "off"); fails with a message for anything else.
index::Result<Endpoint> parse_endpoint(const std::string& text);

struct ServerOptions {
  std::string store_path;
  Endpoint http{"127.0.0.1", 8080, true};
  Endpoint tcp{"127.0.0.1", 9090, true};
  // Threads serving HTTP connections, each with its own share of them
  // (asynchronous: an idle or slow connection holds no thread); as many
  // again answer batches, and as many slices. 0: one per core.
  int http_threads = 0;
  // Batches, and slices, held at once (running and waiting), each kind in a
  // queue of its own; more get 503 busy at once.
  int max_queued_batches = 64;
  // HTTP connections open at once (also kept under the descriptor limit
  // less the TCP connections); at the cap the longest idle one is closed
  // for a new client.
  int max_http_connections = 512;
  // Open TCP connections served at once; more are accepted and closed.
  int max_tcp_connections = 256;
  std::size_t max_body_bytes = 4u << 20;  // larger bodies: 413
  int read_timeout_s = 5;         // a request not whole this long after its first byte is dropped
  int idle_timeout_s = 30;        // a silent connection is closed after this
  double batch_deadline_s = 2.0;  // a /v1/control/batch running longer gets 503
  std::string locator;            // cold locator; empty: the default
  bool log_requests = false;      // one log line per request (else errors only)
  bool ui = true;                 // GET / serves the ground-station page
};

struct ServerStats {
  long long http_requests = 0;
  long long tcp_frames = 0;
  long long tcp_connections_refused = 0;
  long long reloads = 0;
  long long reload_failures = 0;
};

class Server {
 public:
  // Loads the store, binds both endpoints and starts serving. Fails (with
  // one line) on a bad store, a bad option or an endpoint that cannot bind.
  static index::Result<std::unique_ptr<Server>> start(const ServerOptions& options);
  ~Server();  // stop()
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int http_port() const;  // -1 when disabled
  int tcp_port() const;

  // Loads path (empty: the current store's path) and swaps it in; on failure
  // the old store keeps serving and the error is returned.
  index::Status reload(const std::string& path = {});

  // Stops accepting, lets in-flight requests finish, closes connections.
  void stop();

  ServerStats stats() const;
  std::string store_path() const;

  class Impl;

 private:
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace flatmpc::server
