// A server for a test: the Np = 2 store unless options name another, both
// endpoints on free loopback ports, 8 HTTP workers. Stops when released.
#pragma once

#include <memory>

#include "flatmpc/server/server.hpp"
#include "store_fixture.hpp"

namespace flatmpc::testing {

inline std::unique_ptr<server::Server> start_server(server::ServerOptions o = {}) {
  if (o.store_path.empty()) o.store_path = store_with_horizon(2);
  o.http = {"127.0.0.1", 0, true};
  o.tcp = {"127.0.0.1", 0, true};
  o.http_threads = 8;
  auto s = server::Server::start(o);
  EXPECT_TRUE(s) << s.error().message;
  return s ? std::move(s).value() : nullptr;
}

}  // namespace flatmpc::testing
