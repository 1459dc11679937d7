#include "vehicles.hpp"

#include <algorithm>
#include <vector>

namespace flatmpc::server {

void VehicleTable::seen(const std::string& id, const index::StateVector& x, const index::Control& c,
                        int queries, Clock::time_point now) {
  std::lock_guard lock(mutex_);
  auto it = entries_.find(id);
  if (it == entries_.end()) {
    if (entries_.size() >= kMaxVehicles) {
      auto oldest = std::min_element(
          entries_.begin(), entries_.end(),
          [](const auto& a, const auto& b) { return a.second.last < b.second.last; });
      entries_.erase(oldest);
    }
    it = entries_.emplace(id, Entry{}).first;
    it->second.window_start = now;
  }
  Entry& e = it->second;
  e.x = x;
  e.control = c;
  e.last = now;
  e.window_queries += queries;
  const double elapsed = std::chrono::duration<double>(now - e.window_start).count();
  if (elapsed >= 1.0) {  // a new rate each second
    e.rate_hz = static_cast<double>(e.window_queries) / elapsed;
    e.window_queries = 0;
    e.window_start = now;
  }
}

nlohmann::ordered_json VehicleTable::to_json(double window_s, Clock::time_point now) const {
  struct Row {
    std::string id;
    Entry e;
  };
  std::vector<Row> rows;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [id, e] : entries_) {
      if (std::chrono::duration<double>(now - e.last).count() <= window_s) rows.push_back({id, e});
    }
  }
  std::sort(rows.begin(), rows.end(),
            [](const Row& a, const Row& b) { return a.e.last > b.e.last; });
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const Row& r : rows) {
    const Entry& e = r.e;
    const double age = std::chrono::duration<double>(now - e.last).count();
    // Before a first full second, the rate so far.
    const double window = std::chrono::duration<double>(e.last - e.window_start).count();
    const double rate = e.rate_hz > 0 || window <= 0 ? e.rate_hz : e.window_queries / window;
    list.push_back({{"id", r.id},
                    {"x", {e.x(0), e.x(1), e.x(2), e.x(3), e.x(4), e.x(5)}},
                    {"region", e.control.region},
                    {"v", {e.control.v(0), e.control.v(1), e.control.v(2)}},
                    {"u",
                     {{"thrust", e.control.u.thrust},
                      {"roll", e.control.u.roll},
                      {"pitch", e.control.u.pitch}}},
                    {"rate_hz", rate},
                    {"age_s", age}});
  }
  return {{"vehicles", std::move(list)}};
}

}  // namespace flatmpc::server
