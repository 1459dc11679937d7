// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// The answer in a region: the first move v at its KKT point and
// u = phi_psi(v) clamped into U.
static const char* const kCRuntimeAnswer = R"C(
static fmpc_real fmpc_clamp(fmpc_real v, fmpc_real lo, fmpc_real hi) {
  return v < lo ? lo : (v > hi ? hi : v);
}

static void fmpc_answer(int32_t region, const fmpc_real* x, fmpc_real psi, const fmpc_kkt* s,
                        fmpc_output* out) {
  fmpc_real v[3], w3, thrust, roll = 0, pitch = 0;
  int i;
  /* v = Zu u + Zx x with u = -M_A' lam. (Forming u first loses fewer
     digits in float than the product Zu M' applied to large multipliers.) */
  fmpc_real u[FMPC_NZ];
  int l, c;
  FMPC_MARK(FMPC_STEP_ANSWER, 1);
  for (i = 0; i < 3; ++i) v[i] = fmpc_dot6(&fmpc_Zx[i * 6], x);
  if (s->k > 0) {
    for (c = 0; c < FMPC_NZ; ++c) u[c] = 0;
    for (l = 0; l < s->k; ++l) fmpc_mrow_sub(s->rows[l], s->lam[l], u);
    for (i = 0; i < 3; ++i) v[i] += fmpc_dot(&fmpc_Zu[i * FMPC_NZ], u, FMPC_NZ);
  }
  w3 = v[2] + FMPC_G;
  thrust = FMPC_SQRT(v[0] * v[0] + v[1] * v[1] + w3 * w3);
  if (thrust != 0) {
    const fmpc_real sn = FMPC_SIN(psi), cs = FMPC_COS(psi);
    const fmpc_real a = fmpc_clamp((v[0] * sn - v[1] * cs) / thrust, -1, 1);
    roll = FMPC_ASIN(a);
    pitch = FMPC_ATAN((v[0] * cs + v[1] * sn) / w3);
  }
  out->region = region;
  for (i = 0; i < 3; ++i) out->v[i] = v[i];
  out->thrust = fmpc_clamp(thrust, 0, FMPC_TMAX);
  out->roll = fmpc_clamp(roll, -FMPC_EPS_MAX, FMPC_EPS_MAX);
  out->pitch = fmpc_clamp(pitch, -FMPC_EPS_MAX, FMPC_EPS_MAX);
  FMPC_MARK(FMPC_STEP_ANSWER, 0);
}
)C";
