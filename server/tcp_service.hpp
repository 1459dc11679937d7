// Internal to the server: the binary TCP protocol (SPEC section 5,
// docs/protocol.md) on the socket API. One thread per connection, at most
// max_tcp_connections at once; frames are answered in order, in batches
// (pipelining).
#pragma once

#include <condition_variable>
#include <memory>
#include <mutex>
#include <set>
#include <thread>

#include "server_state.hpp"

namespace flatmpc::server {

class TcpService {
 public:
  static index::Result<std::unique_ptr<TcpService>> start(ServerState& state);
  ~TcpService();
  int port() const { return port_; }
  // Stops accepting; each connection answers the frames it has read, then
  // closes. Returns when every connection thread has ended.
  void stop();

 private:
  explicit TcpService(ServerState& state) : state_(state) {}
  void accept_loop();
  void serve_connection(int fd);

  ServerState& state_;
  int listen_fd_ = -1;
  int wake_[2] = {-1, -1};  // a pipe: written once by stop()
  int port_ = -1;
  std::thread acceptor_;
  std::mutex mutex_;
  std::condition_variable idle_;
  int active_ = 0;
  std::set<int> open_;  // connection sockets, for stop()
  bool stopped_ = false;
  bool stopping() {
    std::lock_guard lock(mutex_);
    return stopped_;
  }
};

}  // namespace flatmpc::server
