// Clients of the control server (SPEC sections 4 and 5): the vehicle's TCP
// client and the ground station's HTTP client, with one deadline for each
// answer, resends on new connections within it, and one-line errors that
// name the server.
//
// Thread-safety: a client owns one connection; use one client per thread.
#pragma once

#include <memory>
#include <string>

#include "flatmpc/api/json_codec.hpp"
#include "flatmpc/index/control.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::client {

struct ServerUrl {
  enum class Scheme { kHttp, kTcp } scheme = Scheme::kHttp;
  std::string host;
  int port = 0;
  std::string text() const;  // "http://host:port"
};

// "http://HOST:PORT" or "tcp://HOST:PORT"; a one-line error otherwise.
index::Result<ServerUrl> parse_server_url(const std::string& url);

struct ClientOptions {
  double connect_timeout_s = 2.0;
  // The deadline of one whole answer from control()'s call: connecting,
  // reconnecting, sending and reading, whatever the server's pace. HTTP
  // answers are read at most 1 MiB long (else an error at once).
  double timeout_s = 2.0;
  // Answers are pure functions of the store, so a query may be asked again:
  // one unanswered this long is sent again on a new connection (behind the
  // nginx front, to another replica: a hung one cannot hold the vehicle up).
  // 0: wait for the whole deadline on one connection.
  double resend_after_s = 0.1;
  // New connections an answer may take after the first (broken, refused or
  // unanswered ones), all within timeout_s; a refused one waits
  // retry_pause_s first (a front restarting takes tens of milliseconds).
  int reconnects = 16;
  double retry_pause_s = 0.025;

  // One line naming the bad option, or Ok.
  index::Status is_valid() const;
};

struct Reply {
  index::EvalStatus status = index::EvalStatus::kOk;  // kOk or kOutsideFeasibleSet
  index::Control control;                             // when kOk (TCP answers carry no sequence)
};

class ControlClient {
 public:
  virtual ~ControlClient() = default;
  // An error when the server cannot be reached, times out, refuses the
  // query as bad, or answers something that is not an answer; over TCP also
  // for a nearest-mode query (the binary frame cannot carry the mode).
  virtual index::Result<Reply> control(const api::ControlQuery& q) = 0;
  virtual std::string url() const = 0;
};

// Connects lazily (the first query) and again after a broken connection.
std::unique_ptr<ControlClient> make_client(const ServerUrl& url, const ClientOptions& options = {});

}  // namespace flatmpc::client
