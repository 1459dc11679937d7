#include "flatmpc/client/mission.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace flatmpc::client {

index::Result<std::vector<Waypoint>> parse_waypoints(const std::string& json_text) {
  using index::ErrorCode;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::exception& e) {
    // e.g. "[json.exception.parse_error.101] parse error at line 1, column 2: ..."
    // or "[json.exception.out_of_range.406] number overflow parsing '1e999'"
    const std::string what = e.what();
    const auto at = what.find("] ");
    return index::make_error(ErrorCode::kInvalidArgument,
                             "not JSON: " + (at == std::string::npos ? what : what.substr(at + 2)));
  }
  if (!j.is_object() || !j.contains("waypoints") || !j["waypoints"].is_array())
    return index::make_error(ErrorCode::kInvalidArgument,
                             "expected {\"waypoints\": [{\"p\": [x, y, z], \"hold_s\": s}, ...]}");
  const nlohmann::json& list = j["waypoints"];
  if (list.empty()) return index::make_error(ErrorCode::kInvalidArgument, "no waypoints");
  std::vector<Waypoint> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const nlohmann::json& w = list[i];
    const std::string at = "waypoint " + std::to_string(i) + ": ";
    if (!w.is_object()) return index::make_error(ErrorCode::kInvalidArgument, at + "not an object");
    if (!w.contains("p") || !w["p"].is_array() || w["p"].size() != 3)
      return index::make_error(ErrorCode::kInvalidArgument, at + "\"p\" must be [x, y, z]");
    Waypoint wp;
    for (int d = 0; d < 3; ++d) {
      const nlohmann::json& v = w["p"][static_cast<std::size_t>(d)];
      if (!v.is_number() || !std::isfinite(v.get<double>()))
        return index::make_error(ErrorCode::kInvalidArgument,
                                 at + "\"p\" must be three finite numbers (m)");
      wp.p(d) = v.get<double>();
    }
    if (!w.contains("hold_s") || !w["hold_s"].is_number() ||
        !std::isfinite(w["hold_s"].get<double>()) || w["hold_s"].get<double>() < 0)
      return index::make_error(ErrorCode::kInvalidArgument,
                               at + "\"hold_s\" must be a finite number of seconds >= 0");
    wp.hold_s = w["hold_s"].get<double>();
    out.push_back(wp);
  }
  return out;
}

index::Result<std::vector<Waypoint>> load_waypoints(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return index::make_error(index::ErrorCode::kIo, "cannot read " + path);
  std::ostringstream text;
  text << in.rdbuf();
  auto w = parse_waypoints(text.str());
  if (!w) return index::make_error(w.error().code, path + ": " + w.error().message);
  return w;
}

MissionTracker::MissionTracker(std::vector<Waypoint> waypoints, double reach, double Ts)
    : waypoints_(std::move(waypoints)), reach_(reach), Ts_(Ts), reached_(waypoints_.size(), -1) {}

Eigen::Vector3d MissionTracker::update(int k, const Eigen::Vector3d& position) {
  if (waypoints_.empty()) return Eigen::Vector3d::Zero();
  const Waypoint& w = waypoints_[static_cast<std::size_t>(current_)];
  if ((position - w.p).norm() <= reach_) {
    if (inside_since_ < 0) inside_since_ = k;
    // Held for hold_s once (k - inside_since) steps of Ts have passed.
    if (reached_[static_cast<std::size_t>(current_)] < 0 &&
        (k - inside_since_) * Ts_ >= w.hold_s - 1e-9) {
      reached_[static_cast<std::size_t>(current_)] = inside_since_;
      if (current_ + 1 < static_cast<int>(waypoints_.size())) {
        ++current_;
        inside_since_ = -1;
      }
    }
  } else {
    inside_since_ = -1;
  }
  return waypoints_[static_cast<std::size_t>(current_)].p;
}

}  // namespace flatmpc::client
