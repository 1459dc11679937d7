// What a client believes of a server's answer before a vehicle flies it
// (issue 29: a lying server's NaN, Inf or 1e308 once reached the vehicle's
// inputs). Both transports' decoders apply the first check; the vehicle's
// remote source, which knows its model, the second.
#pragma once

#include <string>

#include "flatmpc/index/control.hpp"
#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::client {

// A control answer's shape: every number finite, a region id >= 0. An error
// (kCorrupt) naming the first field that fails.
index::Status check_answer(const index::Control& c);

// The same, and the answer fits the vehicle's model at yaw psi: thrust in
// [0, Tmax] and roll, pitch within eps_max (up to kAnswerTolerance,
// relative), |v_i| at most Tmax + g, u = phi_psi(v) clamped into U (within
// kAnswerTolerance), and the region below regions when regions > 0.
inline constexpr double kAnswerTolerance = 1e-6;
index::Status check_answer(const index::Control& c, const index::Model& model, double psi,
                           int regions = 0);

}  // namespace flatmpc::client
