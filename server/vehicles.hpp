// Internal to the server: the vehicles seen lately, for the ground-station
// page (GET /v1/vehicles, docs/http.md). TCP: one vehicle a connection;
// HTTP: a query's optional "vehicle" name. Bounded: at most kMaxVehicles
// entries, the one seen longest ago dropped for a new one, so a flood of
// names cannot grow memory. Read-only for HTTP clients.
//
// Thread-safety: every member may be called from any thread.
#pragma once

#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <unordered_map>

#include "flatmpc/index/control.hpp"

namespace flatmpc::server {

class VehicleTable {
 public:
  static constexpr std::size_t kMaxVehicles = 256;
  using Clock = std::chrono::steady_clock;

  // One answered query of vehicle id (queries counts those since the last
  // report, for senders that report in batches).
  void seen(const std::string& id, const index::StateVector& x, const index::Control& c,
            int queries = 1, Clock::time_point now = Clock::now());
  // {"vehicles": [{"id", "x", "region", "v", "u", "rate_hz", "age_s"}, ...]}
  // of those seen within window_s, the most recently seen first.
  nlohmann::ordered_json to_json(double window_s = 10.0,
                                 Clock::time_point now = Clock::now()) const;

 private:
  struct Entry {
    index::StateVector x = index::StateVector::Zero();
    index::Control control;
    Clock::time_point last;
    // Queries counted in the current rate window and when it began; the
    // last full window's rate.
    Clock::time_point window_start;
    long long window_queries = 0;
    double rate_hz = 0.0;
  };
  mutable std::mutex mutex_;
  std::unordered_map<std::string, Entry> entries_;
};

}  // namespace flatmpc::server
