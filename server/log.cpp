#include "log.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <map>
#include <mutex>
#include <string>

namespace flatmpc::server {

namespace {

std::mutex mutex;

struct Budget {
  long long second = -1;
  int lines = 0;
  long long suppressed = 0;  // dropped since the last line printed
};

// Whether a warning of this event may be printed now; *dropped receives the
// count dropped before it.
bool within_budget(std::string_view event, long long second, long long* dropped) {
  static std::map<std::string, Budget, std::less<>> budgets;
  auto it = budgets.find(event);
  if (it == budgets.end()) it = budgets.emplace(std::string(event), Budget{}).first;
  Budget& b = it->second;
  if (b.second != second) {
    b.second = second;
    b.lines = 0;
  }
  if (b.lines >= kWarnLinesPerSecond) {
    ++b.suppressed;
    return false;
  }
  ++b.lines;
  *dropped = b.suppressed;
  b.suppressed = 0;
  return true;
}

}  // namespace

void log_event(LogLevel level, std::string_view event, nlohmann::ordered_json fields) {
  const auto now = std::chrono::system_clock::now();
  long long dropped = 0;
  if (level == LogLevel::kWarn) {
    std::lock_guard lock(mutex);
    const auto second =
        std::chrono::duration_cast<std::chrono::seconds>(now.time_since_epoch()).count();
    if (!within_budget(event, second, &dropped)) return;
  }
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const long ms = static_cast<long>(
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char ts[64];
  std::snprintf(ts, sizeof ts, "%04d-%02d-%02dT%02d:%02d:%02d.%03ldZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  nlohmann::ordered_json line = {{"ts", ts},
                                 {"level", level == LogLevel::kInfo   ? "info"
                                           : level == LogLevel::kWarn ? "warn"
                                                                      : "error"},
                                 {"event", event}};
  if (fields.is_object()) {
    for (auto& [k, v] : fields.items()) line[k] = v;
  }
  if (dropped > 0) line["suppressed"] = dropped;
  const std::string text =
      line.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) + "\n";
  std::lock_guard lock(mutex);
  std::fputs(text.c_str(), stderr);
  std::fflush(stderr);
}

}  // namespace flatmpc::server
