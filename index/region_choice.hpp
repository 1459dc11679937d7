// Internal to the index library: how a locator picks among the regions it
// tested, so that it gives the sequential search's answer.
#pragma once

#include <cmath>

#include "flatmpc/index/control.hpp"

namespace flatmpc::index {

// Keeps the answer locate_first_hit() gives: the lowest-id region holding x
// exactly, else the least violated (lowest id on ties) within tolerance.
struct Choice {
  int exact = -1;
  int loose = -1;
  double loose_violation = INFINITY;
  void offer(int id, double v) {
    if (v <= 0.0) {
      if (exact < 0 || id < exact) exact = id;
    } else if (v <= kBoundaryTolerance &&
               (v < loose_violation || (v == loose_violation && id < loose))) {
      loose_violation = v;
      loose = id;
    }
  }
  int best() const { return exact >= 0 ? exact : loose; }
};

}  // namespace flatmpc::index
