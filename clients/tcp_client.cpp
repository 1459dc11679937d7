#include "tcp_client.hpp"

#include "attempts.hpp"
#include "flatmpc/client/answer_check.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace flatmpc::client {
namespace {

index::Error io(const ServerUrl& url, const std::string& what) {
  return index::make_error(index::ErrorCode::kIo, url.text() + ": " + what);
}

timeval to_timeval(double s) {
  timeval tv;
  tv.tv_sec = static_cast<time_t>(s);
  tv.tv_usec = static_cast<suseconds_t>((s - std::floor(s)) * 1e6);
  return tv;
}

}  // namespace

TcpClient::~TcpClient() {
  disconnect();
}

void TcpClient::disconnect() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

index::Status TcpClient::connect(std::chrono::steady_clock::time_point until) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (::getaddrinfo(url_.host.c_str(), std::to_string(url_.port).c_str(), &hints, &res) != 0 ||
      !res) {
    return io(url_, "unknown host");
  }
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) {
    ::freeaddrinfo(res);
    return io(url_, std::string("socket: ") + std::strerror(errno));
  }
  int rc = ::connect(fd, res->ai_addr, res->ai_addrlen);
  ::freeaddrinfo(res);
  if (rc < 0 && errno == EINPROGRESS) {
    pollfd p{fd, POLLOUT, 0};
    rc = ::poll(
        &p, 1,
        std::min(Attempts::ms_until(until), static_cast<int>(options_.connect_timeout_s * 1000)));
    if (rc == 0) {
      ::close(fd);
      return io(url_, "connect timed out");
    }
    int err = 0;
    socklen_t len = sizeof err;
    ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
    errno = err;
    rc = err ? -1 : 0;
  }
  if (rc < 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    return io(url_, "cannot connect: " + why);
  }
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  const timeval tv = to_timeval(options_.timeout_s);
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  fd_ = fd;
  return index::Ok{};
}

index::Result<api::ResponseFrame> TcpClient::round_trip(
    const api::RequestFrame& f, std::chrono::steady_clock::time_point until) {
  const auto out = api::encode(f);
  if (::send(fd_, out.data(), out.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(out.size()))
    return io(url_, "connection broken while sending");
  std::uint8_t in[api::kResponseBytes];
  std::size_t got = 0;
  while (got < sizeof in) {
    // Each wait only as long as the attempt leaves: a server that dribbles
    // a byte at a time cannot stretch the answer (it once took 21 s of a
    // 2 s timeout).
    pollfd p{fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, Attempts::ms_until(until));
    if (ready < 0 && errno == EINTR) continue;
    const ssize_t n = ready > 0 ? ::recv(fd_, in + got, sizeof in - got, 0) : -1;
    if (n < 0 && errno == EINTR) continue;
    if (ready == 0 || (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)))
      return io(url_, "no answer");
    if (n <= 0) return io(url_, "connection closed by the server");
    got += static_cast<std::size_t>(n);
  }
  return api::decode_response(in);
}

index::Result<Reply> TcpClient::control(const api::ControlQuery& q) {
  // The 64-byte frame has no field for the mode: a nearest-mode query sent
  // as a frame would come back strict. The hint needs none: the server walks
  // from the connection's previous answer (docs/protocol.md).
  if (q.mode != index::LookupMode::kStrict)
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             url_.text() +
                                 ": nearest mode is not in the TCP protocol (its frame has no "
                                 "field for it); ask over http:// instead");
  api::RequestFrame f;
  f.id = next_id_++;
  f.x = q.x;
  f.psi = q.psi;
  // Until the deadline: a broken or refused connection is made again, and
  // an unanswered query is sent again on a new connection (the answer is
  // pure; behind the front the new connection goes to another replica).
  Attempts attempts(options_);
  index::Result<api::ResponseFrame> r = io(url_, "not connected");
  bool connected = false;  // the last failure was a round trip, not a connect
  while (attempts.next()) {
    if (fd_ < 0) {
      if (auto c = connect(attempts.deadline()); !c) {
        r = c.error();
        connected = false;
        attempts.pause();
        continue;
      }
    }
    connected = true;
    r = round_trip(f, attempts.attempt_deadline());
    if (r) break;
    disconnect();
  }
  if (!r && attempts.expired()) {
    // After a failed connect, say why (its message is "URL: why").
    const std::string& last = r.error().message;
    const std::string why = connected ? "" : " (" + last.substr(url_.text().size() + 2) + ")";
    return io(url_, "no answer within " + std::to_string(options_.timeout_s) + " s" + why);
  }
  if (!r) return r.error();
  const api::ResponseFrame& a = r.value();
  if (a.magic != api::kResponseMagic || a.id != f.id) {
    disconnect();  // the framing can no longer be trusted
    return index::make_error(index::ErrorCode::kCorrupt,
                             url_.text() + ": not an answer to this query (magic or id)");
  }
  if (a.status == api::FrameStatus::kBadRequest) {
    return index::make_error(index::ErrorCode::kInvalidArgument,
                             url_.text() + ": the server refused the query (status 2)");
  }
  Reply reply;
  if (a.status == api::FrameStatus::kOutsideFeasibleSet) {
    reply.status = index::EvalStatus::kOutsideFeasibleSet;
    return reply;
  }
  if (a.status != api::FrameStatus::kOk) {
    return index::make_error(
        index::ErrorCode::kCorrupt,
        url_.text() + ": unknown status " + std::to_string(static_cast<int>(a.status)));
  }
  reply.control.region = a.region;
  reply.control.v = a.v;
  reply.control.u.thrust = a.thrust;
  reply.control.u.roll = a.roll;
  reply.control.u.pitch = a.pitch;
  reply.control.cost = a.cost;
  // A well-framed status 0 proves nothing of the numbers in it.
  if (auto s = check_answer(reply.control); !s)
    return index::make_error(index::ErrorCode::kCorrupt, url_.text() + ": " + s.error().message);
  return reply;
}

}  // namespace flatmpc::client
