// Internal to the index library: how a locator picks among the regions it
// tested, so that it gives the sequential search's answer.
#pragma once

#include <cmath>

#include "flatmpc/index/control.hpp"

namespace flatmpc::index {

// The least violated region within the boundary tolerance, the lowest id on
// ties (offers in any order): the answer when no region holds x exactly.
struct LooseChoice {
  int id = -1;
  double violation = INFINITY;
  // v: the region's violation at x, > 0 (it does not hold x exactly).
  void offer(int region, double v) {
    if (v <= kBoundaryTolerance && (v < violation || (v == violation && region < id))) {
      violation = v;
      id = region;
    }
  }
};

// The answer locate_first_hit() gives, whatever order the regions are
// tested in: the lowest-id region holding x exactly, else the LooseChoice.
// (The one statement of that rule: locate_first_hit, every locator and the
// linear search, which breaks exact ties by cost as MPT3 does, use it.)
struct Choice {
  int exact = -1;
  LooseChoice loose;
  void offer(int id, double v) {
    if (v <= 0.0) {
      if (exact < 0 || id < exact) exact = id;
    } else {
      loose.offer(id, v);
    }
  }
  int best() const { return exact >= 0 ? exact : loose.id; }
};

}  // namespace flatmpc::index
