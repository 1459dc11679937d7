// Internal to the server: the parameters of GET /v1/slice (docs/http.md),
// a plane through the state space drawn by the ground-station page.
#pragma once

#include <array>
#include <string>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::server {

inline constexpr int kMaxSliceRes = 400;

struct SliceQuery {
  std::array<int, 2> axes{0, 1};                       // I (columns), J (rows)
  index::StateVector at = index::StateVector::Zero();  // the other four coordinates
  std::array<double, 2> lo{}, hi{};                    // the axes' ranges
  int res = 100;                                       // pixels a side
};

// From the request target "/v1/slice?axes=I,J&at=x1,...,x6&lo=a,b&hi=A,B&res=N".
// axes is required (two different ids 0..5); at defaults to 0, lo and hi to
// X's bounds on the axes, res to 100 (1..400). A one-line error naming the
// field otherwise.
index::Result<SliceQuery> parse_slice(const std::string& target, const index::ExplicitMpc& mpc);

}  // namespace flatmpc::server
