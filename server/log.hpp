// Internal to the server: structured logs, one JSON object per line on
// stderr ({"ts": ISO-8601 UTC, "level", "event", ...fields}), safe from any
// thread. Warnings, which clients can provoke at will (bad frames, bad
// bodies), are rate limited: at most kWarnLinesPerSecond lines of one event
// a second; the next line printed says how many were dropped
// ("suppressed": K).
#pragma once

#include <nlohmann/json.hpp>
#include <string_view>

namespace flatmpc::server {

enum class LogLevel { kInfo, kWarn, kError };

inline constexpr int kWarnLinesPerSecond = 20;

void log_event(LogLevel level, std::string_view event, nlohmann::ordered_json fields = {});

}  // namespace flatmpc::server
