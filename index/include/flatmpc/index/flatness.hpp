// Differential flatness maps between the physical inputs u = (T, phi, theta)
// and the flat input v (paper eq. 2 and 4), and membership tests for the
// input sets U and V* (SPEC section 1).
//
// psi is the yaw angle in rad; T is the normalised thrust in m/s^2; phi (roll)
// and theta (pitch) are in rad. All functions are pure and thread-safe.
#pragma once

#include "flatmpc/index/problem.hpp"

namespace flatmpc::index {

struct Attitude {
  double thrust = 0.0;  // T, m/s^2
  double roll = 0.0;    // phi, rad
  double pitch = 0.0;   // theta, rad
};

// u = phi_psi(v). Defined for v3 > -g; at the apex v = (0, 0, -g) it returns
// zero thrust and zero angles (the limit along the vertical axis).
Attitude phi_psi(const InputVector& v, double psi, double g);

// v = h_psi(u): the acceleration the thrust and attitude produce.
InputVector h_psi(const Attitude& u, double psi, double g);

// True when u is in U = {0 <= T <= Tmax, |phi| <= eps_max, |theta| <= eps_max},
// each bound relaxed by tol (absolute).
bool in_input_set(const Attitude& u, const Model& model, double tol = 0.0);

// The applied input for a flat input v of a law (v in S_v up to round-off):
// phi_psi(v) with thrust and angles clamped into U. Near the apex a round-off
// of 1e-13 in v can swing the angles by tenths of a radian although the
// thrust is ~0, so the clamp keeps u in U while h_psi(u) stays within the
// thrust (and the round-off) of v; away from the apex it changes nothing.
Attitude applied_input(const InputVector& v, double psi, const Model& model);

// True when v is in V* = {r <= tan(eps_max) w3, |w| <= Tmax}, w = v + g e3,
// r = |(w1, w2)|, each inequality relaxed by rel_tol * Tmax.
bool in_yaw_free_set(const InputVector& v, const Model& model, double rel_tol = 0.0);

}  // namespace flatmpc::index
