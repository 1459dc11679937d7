// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// The dual active-set (Goldfarb-Idnani) solve of the QP in least-distance
// form, cold or started from a region's active set.
static const char* const kCRuntimeQp = R"C(
/* A start for the dual active-set solve from the active set in s (a region
   near x, its multipliers at x solved): the rows with a negative multiplier
   leave, the most negative first, until the rest have none; then u is the
   least-norm point of M_A u = d_A, which with multipliers >= 0 solves the
   subproblem of those rows, as the method's every step does. 0 (a cold
   start) where a set is dependent or *left cannot pay for a solve (a
   test's cost each). */
static int fmpc_dual_start(fmpc_kkt* s, fmpc_rhs* d, int32_t* left) {
  int i, c;
  for (;;) {
    int worst = -1;
    fmpc_real most = 0;
    for (i = 0; i < s->k; ++i) {
      if (s->lam[i] < most) {
        most = s->lam[i];
        worst = i;
      }
    }
    if (worst < 0) break;
    for (i = worst; i + 1 < s->k; ++i) s->rows[i] = s->rows[i + 1];
    --s->k;
    if (!fmpc_spend(left, FMPC_COST_TEST) || !fmpc_kkt_solve(s, d, 0)) return 0;
  }
  for (c = 0; c < FMPC_NZ; ++c) s->u[c] = 0;
  for (i = 0; i < s->k; ++i) fmpc_mrow_sub(s->rows[i], s->lam[i], s->u);
  return 1;
}

/* Dual active-set (Goldfarb-Idnani) solve of min |u|^2/2 s.t. M u <= d, the
   QP in least-distance form. 1: optimal (working set in s); 0: infeasible;
   -1: out of iterations, or of *left. An iteration is a step and the scan
   for the most violated row after a full one: each is paid for (and
   marked) at its step, the first scan before the loop, so a solve costs at
   most FMPC_MAX_QP_ITER + 1 iterations. */
static int fmpc_dual_qp(fmpc_rhs* d, fmpc_kkt* s, int warm, int32_t* left) {
  fmpc_real r[FMPC_NZ], z[FMPC_NZ], mj[FMPC_NZ], lamj;
  int it, i, c;
  if (!(FMPC_QP_WARM && warm && fmpc_dual_start(s, d, left))) {
    s->k = 0;
    for (c = 0; c < FMPC_NZ; ++c) s->u[c] = 0;
  }
  FMPC_MARK(FMPC_STEP_QP_ITERATION, 1);
  if (!fmpc_spend(left, FMPC_COST_QP_ITERATION)) return -1;
  for (it = 0; it < FMPC_MAX_QP_ITER; ++it) {
    int j = -1;
    fmpc_real most = FMPC_PRIMAL_TOL;
    for (i = 0; i < FMPC_M; ++i) {
      const fmpc_real v = (fmpc_mrow_dot(i, s->u) - fmpc_d(d, i)) / fmpc_Mnorm[i];
      if (v > most) {
        most = v;
        j = i;
      }
    }
    if (j < 0) return 1;
    lamj = 0;
    for (; it < FMPC_MAX_QP_ITER; ++it) {
      /* n = -M_j'; r = (N'N)^{-1} N'n = (M_W M_W')^{-1} M_W M_j'; z = n - N r. */
      fmpc_real zn, t1 = 1e30f, t2 = 1e30f, t;
      int l = -1;
      FMPC_MARK(FMPC_STEP_QP_ITERATION, 2);
      if (!fmpc_spend(left, FMPC_COST_QP_ITERATION)) return -1;
      for (c = 0; c < FMPC_NZ; ++c) mj[c] = 0;
      fmpc_mrow_add(j, 1, mj);
      for (i = 0; i < s->k; ++i) r[i] = fmpc_mrow_dot(s->rows[i], mj);
      if (s->k > 0) fmpc_chol_solve(s, r);
      for (c = 0; c < FMPC_NZ; ++c) z[c] = -mj[c];
      for (i = 0; i < s->k; ++i) fmpc_mrow_add(s->rows[i], r[i], z);
      zn = -fmpc_dot(z, mj, FMPC_NZ);
      for (i = 0; i < s->k; ++i) {
        if (r[i] > 0 && s->lam[i] / r[i] < t1) {
          t1 = s->lam[i] / r[i];
          l = i;
        }
      }
      if (zn > FMPC_PIVOT_TOL * fmpc_Mnorm2[j]) {
        t2 = (fmpc_dot(mj, s->u, FMPC_NZ) - fmpc_d(d, j)) / zn;
      }
      if (l < 0 && !(t2 < 1e29f)) return 0; /* a dual ray: infeasible */
      t = t2 < t1 ? t2 : t1;
      if (t2 < 1e29f) {
        for (c = 0; c < FMPC_NZ; ++c) s->u[c] += t * z[c];
      }
      for (i = 0; i < s->k; ++i) s->lam[i] -= t * r[i];
      lamj += t;
      if (t2 <= t1) {
        /* Full step: j joins the working set, kept sorted (a full set
           cannot take another independent row: round-off, give up). */
        int pos = s->k;
        if (s->k >= FMPC_NZ) return -1;
        while (pos > 0 && s->rows[pos - 1] > j) {
          s->rows[pos] = s->rows[pos - 1];
          s->lam[pos] = s->lam[pos - 1];
          --pos;
        }
        s->rows[pos] = (uint8_t)j;
        s->lam[pos] = lamj;
        ++s->k;
        if (!fmpc_factor(s)) return -1;
        break;
      }
      /* Partial step: the blocking row l leaves. */
      for (i = l; i + 1 < s->k; ++i) {
        s->rows[i] = s->rows[i + 1];
        s->lam[i] = s->lam[i + 1];
      }
      --s->k;
      if (s->k > 0 && !fmpc_factor(s)) return -1;
    }
  }
  return -1;
}

/* The solve above, its last iteration's mark ended on every way out. */
static int fmpc_qp(fmpc_rhs* d, fmpc_kkt* s, int warm, int32_t* left) {
  const int r = fmpc_dual_qp(d, s, warm, left);
  FMPC_MARK(FMPC_STEP_QP_ITERATION, 0);
  return r;
}
)C";
