#include "cli_util.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <iostream>
#include <sstream>
#include <vector>

namespace flatmpc::app {

namespace {

// The comma-separated finite numbers of text; nullopt with a message.
std::optional<std::vector<double>> parse_numbers(const std::string& text, std::string* error) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string item;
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
    out.push_back(value);
    if (out.size() > 1000) {
      *error = "too many numbers";
      return std::nullopt;
    }
  }
  return out;
}

}  // namespace

std::optional<index::ParamVector> parse_parameter(const std::string& text, int n,
                                                  std::string* error) {
  const auto v = parse_numbers(text, error);
  if (!v) return std::nullopt;
  if (static_cast<int>(v->size()) != n) {
    *error = "expected " + std::to_string(n) + " comma-separated numbers (the problem's " +
             std::to_string(n) + " parameters), got " + std::to_string(v->size());
    return std::nullopt;
  }
  index::ParamVector x(n);
  for (int i = 0; i < n; ++i) x(i) = (*v)[static_cast<std::size_t>(i)];
  return x;
}

std::optional<index::StateVector> parse_state(const std::string& text, std::string* error) {
  const auto v = parse_numbers(text, error);
  if (!v) return std::nullopt;
  const int n = static_cast<int>(v->size());
  index::StateVector x;
  for (int i = 0; i < std::min(n, index::kStateDim); ++i) x(i) = (*v)[static_cast<std::size_t>(i)];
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
