// Internal to the server: structured logs, one JSON object per line on
// stderr ({"ts": ISO-8601 UTC, "level", "event", ...fields}), safe from any
// thread.
#pragma once

#include <nlohmann/json.hpp>
#include <string_view>

namespace flatmpc::server {

enum class LogLevel { kInfo, kWarn, kError };

void log_event(LogLevel level, std::string_view event, nlohmann::ordered_json fields = {});

}  // namespace flatmpc::server
