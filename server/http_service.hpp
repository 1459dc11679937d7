// Internal to the server: the HTTP API (SPEC section 4): its routes, on the
// Boost.Beast transport of http_transport.hpp.
#pragma once

#include <memory>

#include "server_state.hpp"

namespace flatmpc::server {

class HttpService {
 public:
  // Binds and starts the listener thread; fails if the endpoint cannot bind.
  static index::Result<std::unique_ptr<HttpService>> start(ServerState& state);
  ~HttpService();
  int port() const { return port_; }
  void stop();  // in-flight requests finish

  class Impl;

 private:
  HttpService() = default;
  std::unique_ptr<Impl> impl_;
  int port_ = -1;
};

}  // namespace flatmpc::server
