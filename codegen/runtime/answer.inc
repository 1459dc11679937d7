// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// The answer in a region: the first move v at its KKT point and
// u = phi_psi(v) clamped into U.
static const char* const kCRuntimeAnswer = R"C(
#if FMPC_FLOAT
/* 2/pi to 256 bits, the most significant first. */
static const uint32_t fmpc_two_over_pi[8] = {0xA2F9836Eu, 0x4E441529u, 0xFC2757D1u, 0xF534DDC0u,
                                             0xDB629599u, 0x3C439041u, 0xFE5163ABu, 0xDEBBC561u};

/* Limb k of the 128-bit number p (little-endian limbs) shifted left by 32 a + c bits. */
static uint32_t fmpc_shifted_limb(const uint32_t* p, int k, int a, int c) {
  const int hi = k - a, lo = k - a - 1;
  const uint32_t h = hi >= 0 && hi < 4 ? p[hi] : 0u, l = lo >= 0 && lo < 4 ? p[lo] : 0u;
  return c ? (h << c) | (l >> (32 - c)) : h;
}

/* sin and cos of psi with its multiple of pi/2 taken off first, at a cost
   that does not depend on psi's size: below 128 by pi/2 in two parts,
   beyond it exactly, |psi|'s 24-bit significand times the 96 bits of 2/pi
   that matter at its exponent (three 32-bit products), the integer part's
   last two bits the quadrant. The rest, at most pi/4, takes sinf and
   cosf's short way. libm's own reduction of a large angle takes up to
   about 4,400 instructions more on the STM32F405 (at |psi| near 1e14,
   varying with psi's bits), which no per-step cost could be measured to
   cover; fmpc_evaluate takes any finite psi. Off from the double sine and
   cosine of psi by at most 9e-8. */
static void fmpc_sincos(float psi, float* sn, float* cs) {
  union {
    float f;
    uint32_t u;
  } b;
  uint32_t e, m, w[3], p[4], o, sh, t_hi, t_lo;
  uint64_t acc, t;
  int s, k, n;
  float r, sr, cr;
  b.f = psi;
  e = (b.u >> 23) & 0xFFu;
  if (e < 126u) { /* |psi| < 0.5: sinf and cosf take their short way */
    *sn = FMPC_SIN(psi);
    *cs = FMPC_COS(psi);
    return;
  }
  if (e < 134u) {
    /* |psi| < 128: the nearest multiple n of pi/2 taken off with pi/2 in
       two parts, the first of 17 bits (so that n times it, n < 82, is
       exact): off by 2e-10 at most. */
    const float a = b.u >> 31 ? -psi : psi;
    n = (int)(a * 0.636619772f + 0.5f);
    r = (a - (float)n * 1.5707855225f) - (float)n * 1.0804334124e-05f;
    n &= 3;
  } else {
    /* |psi| = m 2^(e - 150). The bits of 2/pi before the window add
       multiples of 4 to |psi| 2/pi, which leave sin and cos as they are. */
    m = (b.u & 0x7FFFFFu) | 0x800000u;
    o = e >= 152u ? e - 152u : 0u;
    s = e >= 152u ? 94 : 246 - (int)e;
    sh = o % 32u;
    for (k = 0; k < 3; ++k) {
      const uint32_t* t2 = &fmpc_two_over_pi[o / 32u + (uint32_t)k];
      w[2 - k] = sh ? (t2[0] << sh) | (t2[1] >> (32u - sh)) : t2[0];
    }
    acc = (uint64_t)m * w[0];
    p[0] = (uint32_t)acc;
    acc = (acc >> 32) + (uint64_t)m * w[1];
    p[1] = (uint32_t)acc;
    acc = (acc >> 32) + (uint64_t)m * w[2];
    p[2] = (uint32_t)acc;
    p[3] = (uint32_t)(acc >> 32);
    /* |psi| 2/pi = p 2^-s: shifted left by 128 - s, limb 4 holds the
       integer part (its last two bits the quadrant), limbs 3 and 2 the
       fraction's first 64 bits. */
    n = (int)(fmpc_shifted_limb(p, 4, (128 - s) / 32, (128 - s) % 32) & 3u);
    t_hi = fmpc_shifted_limb(p, 3, (128 - s) / 32, (128 - s) % 32);
    t_lo = fmpc_shifted_limb(p, 2, (128 - s) / 32, (128 - s) % 32);
    t = (uint64_t)t_hi << 32 | t_lo;
    if (t >> 63) { /* a fraction past 1/2: the next quadrant, less the rest */
      n = (n + 1) & 3;
      r = -(float)(~t) - 1.0f;
    } else {
      r = (float)t;
    }
    r *= 5.42101086e-20f * 1.57079633f; /* 2^-64 pi/2 */
  }
  sr = FMPC_SIN(r);
  cr = FMPC_COS(r);
  *sn = n == 0 ? sr : (n == 1 ? cr : (n == 2 ? -sr : -cr));
  *cs = n == 0 ? cr : (n == 1 ? -sr : (n == 2 ? -cr : sr));
  if (b.u >> 31) *sn = -*sn;
}
#else
/* Double (not run on the board): libm's. */
static void fmpc_sincos(double psi, double* sn, double* cs) {
  *sn = FMPC_SIN(psi);
  *cs = FMPC_COS(psi);
}
#endif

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
  const int slot = fmpc_stored(region);
  FMPC_MARK(FMPC_STEP_ANSWER, 1);
#if FMPC_STORED
  if (slot >= 0) {
    /* Float cannot factor its active set: its stored law, centred, in
       about twice float's precision (gains of 1e5 along a sliver). */
    fmpc_real e[6], t[6];
    const fmpc_real* law = &fmpc_st_v[slot * FMPC_ST_LAW]; /* v(c), F, F's lo parts */
    fmpc_two_diff6(x, &fmpc_st_c[slot * 6], e, t);
    for (i = 0; i < 3; ++i)
      v[i] = fmpc_dot6_twofold(law[i], 0, &law[3 + 6 * i], &law[21 + 6 * i], e, t);
  } else
#endif
  {
    for (i = 0; i < 3; ++i) v[i] = fmpc_dot6(&fmpc_Zx[i * 6], x);
  }
  if (slot < 0 && s->k > 0) {
    for (c = 0; c < FMPC_NZ; ++c) u[c] = 0;
    for (l = 0; l < s->k; ++l) fmpc_mrow_sub(s->rows[l], s->lam[l], u);
    for (i = 0; i < 3; ++i) v[i] += fmpc_dot(&fmpc_Zu[i * FMPC_NZ], u, FMPC_NZ);
  }
  w3 = v[2] + FMPC_G;
  thrust = FMPC_SQRT(v[0] * v[0] + v[1] * v[1] + w3 * w3);
  if (thrust != 0) {
    fmpc_real sn, cs, a;
    fmpc_sincos(psi, &sn, &cs);
    a = fmpc_clamp((v[0] * sn - v[1] * cs) / thrust, -1, 1);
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
