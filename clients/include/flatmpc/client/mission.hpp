// Waypoint missions (`flatmpc sim --waypoints FILE.json`). The model is
// translation-invariant in position, so a hover setpoint p is flown by
// evaluating the law at the error state x - (p, 0, 0, 0): the parameter set X
// then bounds the error, not the position, and a waypoint farther from the
// vehicle than X allows is outside the feasible set until the vehicle comes
// nearer (split long legs).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "flatmpc/index/status.hpp"

namespace flatmpc::client {

struct Waypoint {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();  // hover position, m
  double hold_s = 0.0;                          // time to stay within reach, s
};

// {"waypoints": [{"p": [x, y, z], "hold_s": 2.0}, ...]}: at least one
// waypoint; p three finite numbers; hold_s a finite number >= 0. A one-line
// error naming the entry otherwise.
index::Result<std::vector<Waypoint>> parse_waypoints(const std::string& json_text);
// The same from a file (an error names the file).
index::Result<std::vector<Waypoint>> load_waypoints(const std::string& path);

// Which waypoint the vehicle flies to: the first until it has stayed within
// reach (m, the distance of the measured position) for its hold_s, then the
// next; the last is held to the end.
class MissionTracker {
 public:
  MissionTracker(std::vector<Waypoint> waypoints, double reach, double Ts);
  bool active() const { return !waypoints_.empty(); }
  // The reference for step k at this measured position (call once a step).
  Eigen::Vector3d update(int k, const Eigen::Vector3d& position);
  int current() const { return current_; }
  // Per waypoint, the first step of the stay within reach that completed its
  // hold (-1: never).
  const std::vector<int>& reached_step() const { return reached_; }

 private:
  std::vector<Waypoint> waypoints_;
  double reach_, Ts_;
  int current_ = 0;
  int inside_since_ = -1;
  std::vector<int> reached_;
};

}  // namespace flatmpc::client
