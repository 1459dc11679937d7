// Internal to the server: what the HTTP and TCP services share — the store
// being served (swapped atomically on reload), the options and the metrics.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "flatmpc/api/json_codec.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/server/server.hpp"
#include "metrics.hpp"
#include "vehicles.hpp"

namespace flatmpc::server {

// One loaded store. The quadcopter's has two locators: cold queries use
// `cold`, queries with a hint (HTTP "hint", a TCP connection's previous
// region) `walk`, which is `cold` itself (one shared locator) when that is
// the grid. A store of kind mpqp or lti (SPEC section 13) is `solution`,
// answered by POST /v1/solve only.
struct Snapshot {
  std::optional<Controller> cold;
  std::optional<Controller> walk;
  std::shared_ptr<const index::ExplicitSolution> solution;
  std::string path;
  std::string checksum;  // 16 hex digits
  long long bytes = 0;
  unsigned long long generation = 0;  // unique per load: 1, 2, ...

  bool quadcopter() const { return cold.has_value(); }
  long long regions() const;
  std::string locator_name() const;
  // The one answer of both transports: from the hint (a region id >= 0)
  // `walk`, else `cold`, in the query's mode. HTTP asks for the whole plan
  // (Detail::kPlan), TCP frames carry the first move. On a store of another
  // kind every state is kInvalidInput (the frames carry a quadcopter's).
  EvalStatus answer(const StateVector& x, double psi, LookupMode mode, int hint, Detail detail,
                    Control* out) const;
  // An HTTP query's answer (the whole plan).
  EvalStatus evaluate(const api::ControlQuery& q, Control* out) const {
    return answer(q.x, q.psi, q.mode, q.hint ? *q.hint : -1, Detail::kPlan, out);
  }
};

index::Result<std::shared_ptr<const Snapshot>> open_snapshot(const std::string& path,
                                                             const std::string& locator,
                                                             unsigned long long generation);

class ServerState {
 public:
  explicit ServerState(ServerOptions options) : options_(std::move(options)) {}
  const ServerOptions& options() const { return options_; }
  Metrics& metrics() { return metrics_; }
  VehicleTable& vehicles() { return vehicles_; }

  std::shared_ptr<const Snapshot> current() const {
    std::lock_guard lock(mutex_);
    return snapshot_;
  }
  // Loads path and swaps it in; the old snapshot stays on failure.
  index::Status load(const std::string& path);

 private:
  ServerOptions options_;
  Metrics metrics_;
  VehicleTable vehicles_;
  mutable std::mutex mutex_;
  std::shared_ptr<const Snapshot> snapshot_;
  std::atomic<unsigned long long> loads_{0};  // numbers the snapshots
};

}  // namespace flatmpc::server
