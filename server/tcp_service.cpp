#include "tcp_service.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <vector>

#include "flatmpc/api/tcp_frame.hpp"
#include "log.hpp"

namespace flatmpc::server {
namespace {

using Clock = std::chrono::steady_clock;

// Writes all of buf, or fails (peer gone, or send timeout).
bool send_all(int fd, const std::uint8_t* buf, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::send(fd, buf, n, MSG_NOSIGNAL);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    buf += w;
    n -= static_cast<std::size_t>(w);
  }
  return true;
}

// The receive timeout of one connection (SO_RCVTIMEO). A frame begun must
// be whole within frame_s of its first byte: a peer dribbling a byte every
// 20 s once kept its slot for ever, as the idle timer restarted on any
// byte. Between frames the idle timeout applies.
class ReceiveTimer {
 public:
  ReceiveTimer(int fd, double idle_s, double frame_s)
      : fd_(fd), idle_s_(idle_s), frame_s_(frame_s) {}

  // Before a receive, with part of a frame held or not; false when that
  // frame is past its deadline.
  bool arm(bool partial) {
    if (partial) {
      if (!in_frame_) {
        in_frame_ = true;
        started_ = Clock::now();
      }
      const double left = frame_s_ - std::chrono::duration<double>(Clock::now() - started_).count();
      if (left <= 0) return false;
      set(left);
    } else if (in_frame_) {
      in_frame_ = false;
      set(idle_s_);
    }
    return true;
  }
  bool in_frame() const { return in_frame_; }

 private:
  void set(double seconds) const {
    const auto us = static_cast<long long>(std::max(seconds, 1e-3) * 1e6);
    timeval tv{static_cast<time_t>(us / 1000000), static_cast<suseconds_t>(us % 1000000)};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  int fd_;
  double idle_s_, frame_s_;
  bool in_frame_ = false;
  Clock::time_point started_{};
};

}  // namespace

index::Result<std::unique_ptr<TcpService>> TcpService::start(ServerState& state) {
  const Endpoint& e = state.options().tcp;
  std::unique_ptr<TcpService> s(new TcpService(state));
  auto io_error = [&](const std::string& what) {
    return index::make_error(index::ErrorCode::kIo, "tcp " + e.host + ":" + std::to_string(e.port) +
                                                        ": " + what + ": " + std::strerror(errno));
  };
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(e.port));
  if (inet_pton(AF_INET, e.host.c_str(), &addr.sin_addr) != 1) {
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             "tcp host '" + e.host + "' is not an IPv4 address");
  }
  s->listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (s->listen_fd_ < 0) return io_error("socket");
  const int one = 1;
  ::setsockopt(s->listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(s->listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0)
    return io_error("cannot bind");
  if (::listen(s->listen_fd_, 128) < 0) return io_error("listen");
  socklen_t len = sizeof addr;
  ::getsockname(s->listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  s->port_ = ntohs(addr.sin_port);
  if (::pipe2(s->wake_, O_CLOEXEC) < 0) return io_error("pipe");
  s->acceptor_ = std::thread([raw = s.get()] { raw->accept_loop(); });
  return s;
}

TcpService::~TcpService() {
  stop();
  for (int fd : {listen_fd_, wake_[0], wake_[1]})
    if (fd >= 0) ::close(fd);
}

void TcpService::stop() {
  {
    std::lock_guard lock(mutex_);
    if (stopped_) return;
    stopped_ = true;
  }
  if (wake_[1] >= 0) {
    const char c = 'x';
    [[maybe_unused]] const ssize_t w = ::write(wake_[1], &c, 1);
  }
  if (acceptor_.joinable()) acceptor_.join();
  std::unique_lock lock(mutex_);
  // Connections finish the batch they are answering, then see end of input.
  for (int fd : open_) ::shutdown(fd, SHUT_RD);
  idle_.wait(lock, [this] { return active_ == 0; });
}

void TcpService::accept_loop() {
  for (;;) {
    pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      log_event(LogLevel::kError, "tcp_poll_failed", {{"error", std::strerror(errno)}});
      return;
    }
    if (fds[1].revents) return;
    if (!(fds[0].revents & POLLIN)) continue;
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno != EINTR && errno != EAGAIN && errno != ECONNABORTED) {
        log_event(LogLevel::kWarn, "tcp_accept_failed", {{"error", std::strerror(errno)}});
        if (errno == EMFILE || errno == ENFILE) ::usleep(10000);
      }
      continue;
    }
    {
      std::lock_guard lock(mutex_);
      if (active_ >= state_.options().max_tcp_connections) {
        state_.metrics().tcp_connection_refused();
        ::close(fd);
        log_event(LogLevel::kWarn, "tcp_connection_refused",
                  {{"reason", "too many connections"}, {"limit", active_}});
        continue;
      }
      ++active_;
      open_.insert(fd);
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    // An answer the peer does not take within the read timeout ends the
    // connection (the idle timeout, 30 s, had let a peer that stopped
    // reading hold its slot for 63 s once the socket buffers were full).
    timeval send_tv{state_.options().read_timeout_s, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &send_tv, sizeof send_tv);
    timeval tv{state_.options().idle_timeout_s, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    state_.metrics().tcp_connection_opened();
    std::thread([this, fd] {
      // Nothing a peer sends may end the process: whatever escapes the
      // connection (an allocation that fails under load) closes it alone.
      try {
        serve_connection(fd);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "serve: tcp: connection closed: %s\n", e.what());
      } catch (...) {
        std::fprintf(stderr, "serve: tcp: connection closed: unknown exception\n");
      }
      // A graceful close: closing with unread input makes the kernel send a
      // reset, which can destroy the last answer in flight to the client
      // (the status-2 reply to a bad frame was lost so under load). Send a
      // FIN, then read what the peer still sends for at most 200 ms.
      ::shutdown(fd, SHUT_WR);
      timeval tv{0, 200000};
      ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
      std::uint8_t sink[4096];
      for (int i = 0; i < 16 && ::recv(fd, sink, sizeof sink, 0) > 0; ++i) {
      }
      state_.metrics().tcp_connection_closed();
      std::lock_guard lock(mutex_);
      open_.erase(fd);
      ::close(fd);  // under the lock: stop() never shuts down a reused fd
      if (--active_ == 0) idle_.notify_all();
    }).detach();
  }
}

namespace {
// "address:port" of the connection's peer ("?" when unknown).
std::string peer_name(int fd) {
  sockaddr_storage a{};
  socklen_t len = sizeof a;
  if (::getpeername(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) return "?";
  char host[INET6_ADDRSTRLEN] = "?";
  int port = 0;
  if (a.ss_family == AF_INET) {
    const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
    ::inet_ntop(AF_INET, &v4->sin_addr, host, sizeof host);
    port = ntohs(v4->sin_port);
  } else if (a.ss_family == AF_INET6) {
    const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
    ::inet_ntop(AF_INET6, &v6->sin6_addr, host, sizeof host);
    port = ntohs(v6->sin6_port);
  }
  return std::string(host) + ":" + std::to_string(port);
}
// The vehicle on one connection, for the ground-station page: its last
// answered state, published at most 20 times a second (the table takes a
// lock; a frame takes a microsecond).
class VehiclePublisher {
 public:
  VehiclePublisher(VehicleTable& table, std::string id) : table_(table), id_(std::move(id)) {}
  void answered(const StateVector& x, const Control& c) {
    x_ = x;
    control_ = c;
    ++unpublished_;
  }
  void publish() {
    const auto now = Clock::now();
    if (unpublished_ == 0 || now - published_ < std::chrono::milliseconds(50)) return;
    table_.seen(id_, x_, control_, unpublished_, now);
    published_ = now;
    unpublished_ = 0;
  }

 private:
  VehicleTable& table_;
  std::string id_;
  StateVector x_ = StateVector::Zero();
  Control control_;
  int unpublished_ = 0;
  Clock::time_point published_ = Clock::now() - std::chrono::seconds(1);
};

// Answers the whole frames at the front of in (frames of them) into out,
// each from the hint (the previous answer's region, updated). A frame with
// a bad magic is answered and ends the connection: the frames after it are
// not read (close_after, used counting it).
struct FramesAnswered {
  std::size_t used = 0;  // bytes of in consumed
  bool close_after = false;
};

FramesAnswered answer_frames(ServerState& state, const Snapshot& snap,
                             const std::vector<std::uint8_t>& in, std::size_t frames, int* hint,
                             VehiclePublisher* vehicle, std::vector<std::uint8_t>* out) {
  FramesAnswered done;
  for (std::size_t f = 0; f < frames; ++f, done.used += api::kRequestBytes) {
    const api::RequestFrame req = api::decode_request(
        std::span<const std::uint8_t>(in.data() + done.used, api::kRequestBytes));
    api::ResponseFrame resp;
    if (!req.magic_ok()) {
      resp = api::bad_request_response(req.id);
      done.close_after = true;
      log_event(LogLevel::kWarn, "tcp_bad_magic", {{"magic", req.magic}});
    } else if (!req.finite()) {
      resp = api::bad_request_response(req.id);
      log_event(LogLevel::kWarn, "tcp_bad_request", {{"id", req.id}, {"reason", "non-finite"}});
    } else {
      Control c;
      const auto start = Clock::now();
      // Strict: a frame has no mode (the clients refuse nearest over TCP).
      const EvalStatus s =
          snap.answer(req.x, req.psi, LookupMode::kStrict, *hint, Detail::kFirstMove, &c);
      state.metrics().observe_lookup(std::chrono::duration<double>(Clock::now() - start).count());
      resp = api::response_for(req, s, c);
      *hint = s == EvalStatus::kOk ? c.region : -1;
      if (s == EvalStatus::kOk) vehicle->answered(req.x, c);
    }
    state.metrics().count_tcp_frame(static_cast<int>(resp.status));
    const auto bytes = api::encode(resp);
    out->insert(out->end(), bytes.begin(), bytes.end());
    if (done.close_after) {
      done.used += api::kRequestBytes;
      break;
    }
  }
  return done;
}

}  // namespace

void TcpService::serve_connection(int fd) {
  std::vector<std::uint8_t> in;
  std::vector<std::uint8_t> out;
  std::uint8_t chunk[64 * 1024];
  int hint = -1;                      // the previous answer's region: the walk's start
  unsigned long long hinted_for = 0;  // the snapshot generation the hint belongs to
  ReceiveTimer timer(fd, state_.options().idle_timeout_s, state_.options().read_timeout_s);
  VehiclePublisher vehicle(state_.vehicles(), "tcp " + peer_name(fd));
  for (;;) {
    if (!timer.arm(!in.empty())) {
      log_event(LogLevel::kWarn, "tcp_frame_deadline",
                {{"bytes", in.size()}, {"read_timeout_s", state_.options().read_timeout_s}});
      return;
    }
    // Blocking receive (no poll: one system call less a frame); the idle
    // timeout is SO_RCVTIMEO, and stop() wakes it with shutdown().
    const ssize_t n = ::recv(fd, chunk, sizeof chunk, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      if (timer.in_frame()) {
        log_event(LogLevel::kWarn, "tcp_frame_deadline",
                  {{"bytes", in.size()}, {"read_timeout_s", state_.options().read_timeout_s}});
      } else {
        log_event(LogLevel::kInfo, "tcp_idle_closed",
                  {{"idle_s", state_.options().idle_timeout_s}});
      }
      return;
    }
    if (n <= 0) {
      if (!in.empty() && !stopping()) {
        log_event(LogLevel::kWarn, "tcp_truncated_frame",
                  {{"bytes", in.size()}, {"reason", "client closed mid-frame"}});
      }
      return;
    }
    in.insert(in.end(), chunk, chunk + n);
    const std::size_t frames = in.size() / api::kRequestBytes;
    if (frames == 0) continue;
    const auto snap = state_.current();
    if (snap->generation != hinted_for) {  // a reload: the old region ids mean nothing
      hint = -1;
      hinted_for = snap->generation;
    }
    out.clear();
    const FramesAnswered done = answer_frames(state_, *snap, in, frames, &hint, &vehicle, &out);
    const std::size_t used = done.used;
    const bool close_after = done.close_after;
    in.erase(in.begin(), in.begin() + static_cast<std::ptrdiff_t>(used));
    vehicle.publish();
    if (!send_all(fd, out.data(), out.size())) {
      log_event(LogLevel::kWarn, "tcp_send_failed", {{"reason", "peer gone or send timeout"}});
      return;
    }
    if (close_after) return;
  }
}

}  // namespace flatmpc::server
