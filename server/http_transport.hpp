// Internal to the server: HTTP/1.1 on Boost.Beast (async, one io_context),
// with the limits cpp-httplib could not hold (docs/hardening.md):
// - a request must arrive whole, headers and body, within request_timeout_s
//   of its first byte (a slowloris peer is cut off, whatever its pace);
// - headers are limited to max_header_bytes (431), bodies to max_body_bytes;
// - an idle keep-alive connection holds no thread, and is closed after
//   idle_timeout_s, or sooner when the connection cap is reached and a new
//   client needs its place (the longest idle goes first);
// - pipelined requests are answered in order;
// - an answer must be taken by the peer within write_timeout_s.
// The routes live in HttpService; this class only moves requests.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "flatmpc/index/status.hpp"
#include "flatmpc/server/server.hpp"

namespace flatmpc::server {

struct HttpRequest {
  std::string method, target, path;  // path: target without the query
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  std::string remote;  // peer address
  // The value of a header (case-insensitive name), or nullptr.
  const std::string* header(std::string_view name) const;
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  bool close = false;  // Connection: close after this answer
  // More header fields (the page's Content-Security-Policy): name, value.
  std::vector<std::pair<std::string, std::string>> headers;
};

struct HttpLimits {
  std::size_t max_body_bytes = 4u << 20;
  std::size_t max_header_bytes = 16 * 1024;
  double request_timeout_s = 5.0;
  double idle_timeout_s = 30.0;
  double write_timeout_s = 5.0;
  int max_connections = 512;
  int threads = 2;  // connection threads, one io_context each
  // Lanes for requests that may take long (HttpHandlers::lane), each with
  // threads of its own and a bound on the requests it holds, running and
  // waiting: a full lane answers HttpHandlers::busy at once. So one kind of
  // long request cannot hold up another (a flood of slices once delayed a
  // one-query batch by 2 s), and none waits without bound.
  struct Lane {
    int threads = 2;
    int max_held = 64;
  };
  std::vector<Lane> lanes;
};

struct HttpHandlers {
  // After the headers, before any body byte: true refuses the request with
  // *refusal (the connection closes after it).
  std::function<bool(const HttpRequest& head, HttpResponse* refusal)> check_head;
  // A whole request. Called on the connection's thread, unless lane names
  // one of HttpLimits::lanes (then on a thread of that lane; -1: none).
  std::function<void(const HttpRequest& request, HttpResponse* response)> handle;
  std::function<int(const HttpRequest& request)> lane;
  // The answer to a request whose lane is full (a 503), on the connection's thread.
  std::function<void(const HttpRequest& request, HttpResponse* response)> busy;
  // A request that could not be read: status 400 (malformed or not finished
  // in time) or 431 (headers too large); the answer is sent, then closed.
  std::function<void(int status, const std::string& why, HttpResponse* response)> protocol_error;
};

class HttpTransport {
 public:
  static index::Result<std::unique_ptr<HttpTransport>> start(const Endpoint& endpoint,
                                                             const HttpLimits& limits,
                                                             HttpHandlers handlers);
  ~HttpTransport();
  int port() const { return port_; }
  // Stops accepting, closes idle connections, lets requests being served
  // finish (at most a few seconds), then stops the threads.
  void stop();

  class Impl;

 private:
  HttpTransport() = default;
  std::shared_ptr<Impl> impl_;
  int port_ = -1;
};

}  // namespace flatmpc::server
