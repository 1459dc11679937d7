// Internal to the client library: the schedule of one answer's attempts.
// The whole answer has one deadline (ClientOptions::timeout_s); each attempt
// waits at most resend_after_s of it, then the query goes again on a new
// connection, up to 1 + reconnects attempts.
#pragma once

#include <algorithm>
#include <chrono>
#include <thread>

#include "flatmpc/client/client.hpp"

namespace flatmpc::client {

class Attempts {
 public:
  using Clock = std::chrono::steady_clock;

  explicit Attempts(const ClientOptions& o)
      : options_(o), deadline_(Clock::now() + seconds(o.timeout_s)) {}

  Clock::time_point deadline() const { return deadline_; }
  bool expired() const { return Clock::now() >= deadline_; }
  // The end of the attempt starting now.
  Clock::time_point attempt_deadline() const {
    if (!(options_.resend_after_s > 0)) return deadline_;
    return std::min(deadline_, Clock::now() + seconds(options_.resend_after_s));
  }
  // Counts an attempt; false when none is left (count or time).
  bool next() { return used_++ <= options_.reconnects && (used_ == 1 || !expired()); }
  // Before a new connection after a refused one: retry_pause_s, not past the deadline.
  void pause() const {
    std::this_thread::sleep_until(
        std::min(deadline_, Clock::now() + seconds(options_.retry_pause_s)));
  }
  // Milliseconds to wait (poll) for t to pass, rounded up: a wait rounded
  // down ended up to 1 ms before its attempt's deadline, and then the query
  // went again on a new connection in that last millisecond, even with
  // resend_after_s 0 (once under TSan on a loaded machine, where the
  // answer came back within it).
  static int ms_until(Clock::time_point t) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(t - Clock::now()).count();
    return static_cast<int>(std::clamp<long long>(left, 0, 1 << 30));
  }

 private:
  static Clock::duration seconds(double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
  }
  const ClientOptions& options_;
  Clock::time_point deadline_;
  int used_ = 0;
};

}  // namespace flatmpc::client
