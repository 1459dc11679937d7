#include "cli_util.hpp"

#include <charconv>
#include <cmath>
#include <iostream>
#include <sstream>

namespace flatmpc::app {

std::optional<index::StateVector> parse_state(const std::string& text, std::string* error) {
  index::StateVector x;
  std::stringstream ss(text);
  std::string item;
  int n = 0;
  while (std::getline(ss, item, ',')) {
    const auto first = item.find_first_not_of(' ');
    const auto last = item.find_last_not_of(' ');
    if (first == std::string::npos) {
      *error = "empty entry in \"" + text + "\"";
      return std::nullopt;
    }
    item = item.substr(first, last - first + 1);
    double value = 0.0;
    const auto [ptr, ec] = std::from_chars(item.data(), item.data() + item.size(), value);
    if (ec != std::errc() || ptr != item.data() + item.size() || !std::isfinite(value)) {
      *error = "\"" + item + "\" is not a finite number";
      return std::nullopt;
    }
    if (n < index::kStateDim) x(n) = value;
    ++n;
  }
  if (n != index::kStateDim) {
    *error = "expected 6 comma-separated numbers x,y,z,vx,vy,vz (m, m/s), got " + std::to_string(n);
    return std::nullopt;
  }
  return x;
}

int fail(const std::string& command, const std::string& message, int code) {
  std::cerr << "flatmpc " << command << ": " << message << '\n';
  return code;
}

}  // namespace flatmpc::app
