// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// K's supporting half-spaces: how far x lies beyond the feasible set, and
// the loose answer's tolerance there, found once a query.
static const char* const kCRuntimeFeasible = R"C(
/* How far x lies beyond K's supporting half-spaces: the most one is
   exceeded, or the first excess over FMPC_OUTSIDE_MARGIN (then x is
   outside every region). */
static fmpc_real fmpc_beyond_k(const fmpc_real* x) {
  int i;
  fmpc_real top = -1e30f;
  FMPC_MARK(FMPC_STEP_K_ROWS, 1);
  for (i = 0; i < FMPC_KROWS && top <= FMPC_OUTSIDE_MARGIN; ++i) {
    const fmpc_real e = fmpc_dot6(&fmpc_KH[i * 6], x) - fmpc_Kh[i];
    if (e > top) top = e;
  }
  FMPC_MARK(FMPC_STEP_K_ROWS, 0);
  return top;
}

/* Which side of K's half-spaces x lies on, found once a query (by the
   walk where it turns back, else after a failed walk): known stays 0 until
   then. */
typedef struct {
  int known, outside;
  fmpc_real tol; /* the loose answer's tolerance at x */
} fmpc_k_side;

/* 1 when x lies beyond K's half-spaces by more than FMPC_OUTSIDE_MARGIN
   (outside every region) or *left cannot pay for them; else 0, and in
   k->tol the loose answer's tolerance at x: FMPC_LOOSE_TOL (float's
   resolution of a region's test) where K's rows do not put x outside by
   more than float's rounding of them (FMPC_K_ROUNDING), else the library's
   own, FMPC_LIB_TOL, so that a state just beyond the feasible set stays
   outside, as the library has it. In double the two are the library's.
   Paid and computed the first time only; a query out of its allowance
   since is outside as well (its search has stopped). */
static int fmpc_outside_k(const fmpc_real* x, fmpc_k_side* k, int32_t* left) {
  fmpc_real beyond;
  if (k->known) return k->outside || *left < 0;
  k->known = 1;
  k->outside = 1;
  k->tol = FMPC_LIB_TOL;
  if (!fmpc_spend(left, FMPC_COST_K_ROWS)) return 1;
  beyond = fmpc_beyond_k(x);
  k->tol = beyond > FMPC_K_ROUNDING ? FMPC_LIB_TOL : FMPC_LOOSE_TOL;
  k->outside = beyond > FMPC_OUTSIDE_MARGIN;
  return k->outside;
}
)C";
