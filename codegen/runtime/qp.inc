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

/* Removes working row l of s: its row of the Cholesky factor goes, and
   Givens rotations on columns (i, i + 1) make the rows after it lower
   triangular again (a row's removal never makes a pivot smaller, so no
   test is needed), O(k^2) where a new factorisation is O(k^3). */
static void fmpc_chol_remove(fmpc_kkt* s, int l) {
  fmpc_real* L = s->chol;
  const int k = s->k;
  int i, r, c;
  for (i = l; i + 1 < k; ++i) {
    fmpc_real* below = &L[(i + 1) * FMPC_NZ];
    const fmpc_real p = below[i], q = below[i + 1], h = FMPC_SQRT(p * p + q * q);
    const fmpc_real cs = p / h, sn = q / h;
    below[i] = h;
    below[i + 1] = 0;
    for (r = i + 2; r < k; ++r) {
      fmpc_real* row = &L[r * FMPC_NZ];
      const fmpc_real a = row[i], b = row[i + 1];
      row[i] = cs * a + sn * b;
      row[i + 1] = cs * b - sn * a;
    }
  }
  for (r = l; r + 1 < k; ++r) {
    for (c = 0; c <= r; ++c) L[r * FMPC_NZ + c] = L[(r + 1) * FMPC_NZ + c];
    s->rows[r] = s->rows[r + 1];
    s->lam[r] = s->lam[r + 1];
  }
  s->k = k - 1;
}

/* The solve's working set, kept in the order its rows entered, sorted with
   its multipliers for the callers (fmpc_find, the moves). The factor is
   then stale: a caller that solves with it factors the set again. */
static void fmpc_qp_sorted(fmpc_kkt* s) {
  int a, b;
  for (a = 1; a < s->k; ++a) {
    for (b = a; b > 0 && s->rows[b - 1] > s->rows[b]; --b) {
      const uint8_t row = s->rows[b];
      const fmpc_real lam = s->lam[b];
      s->rows[b] = s->rows[b - 1];
      s->lam[b] = s->lam[b - 1];
      s->rows[b - 1] = row;
      s->lam[b - 1] = lam;
    }
  }
}

/* Dual active-set (Goldfarb-Idnani) solve of min |u|^2/2 s.t. M u <= d, the
   QP in least-distance form. 1: optimal (working set in s); 0: infeasible;
   -1: out of iterations, or of *left. An iteration is a step and the scan
   for the most violated row after a full one: each is paid for (and
   marked) at its step, the first scan before the loop, so a solve costs at
   most FMPC_MAX_QP_ITER + 1 iterations. The working rows' Cholesky factor
   is updated, not formed again: a row that enters appends the row its
   step has solved for already, one that leaves is taken out by rotations
   (session 30; a step took up to 7,400 instructions with a factorisation
   each). */
static int fmpc_dual_qp(fmpc_rhs* d, fmpc_kkt* s, int warm, int32_t* left) {
  fmpc_real y[FMPC_NZ], r[FMPC_NZ], z[FMPC_NZ], mj[FMPC_NZ], lamj;
  int it, i, c;
  if (!(FMPC_QP_WARM && warm && fmpc_dual_start(s, d, left))) {
    s->k = 0;
    for (c = 0; c < FMPC_NZ; ++c) s->u[c] = 0;
  }
  fmpc_d_all(d);
  FMPC_MARK(FMPC_STEP_QP_ITERATION, 1);
  if (!fmpc_spend(left, FMPC_COST_QP_ITERATION)) return -1;
  for (it = 0; it < FMPC_MAX_QP_ITER; ++it) {
    fmpc_real most = FMPC_PRIMAL_TOL;
    const int j = fmpc_qp_scan(s->u, d->v, &most);
    if (j < 0) {
      fmpc_qp_sorted(s);
      return 1;
    }
    lamj = 0;
    for (c = 0; c < FMPC_NZ; ++c) mj[c] = 0;
    fmpc_mrow_add(j, 1, mj);
    for (; it < FMPC_MAX_QP_ITER; ++it) {
      /* n = -M_j'; r = (N'N)^{-1} N'n = (M_W M_W')^{-1} M_W M_j', by the
         factor L: y = L^{-1} M_W M_j', r = L'^{-1} y; z = n - N r. */
      const fmpc_real* wj = &fmpc_W[j * FMPC_M];
      const int k = s->k;
      fmpc_real zn, t1 = 1e30f, t2 = 1e30f, t;
      int l = -1;
      FMPC_MARK(FMPC_STEP_QP_ITERATION, 2);
      if (!fmpc_spend(left, FMPC_COST_QP_ITERATION)) return -1;
      for (i = 0; i < k; ++i) {
        const fmpc_real* Li = &s->chol[i * FMPC_NZ];
        fmpc_real v = wj[s->rows[i]];
        for (c = 0; c < i; ++c) v -= Li[c] * y[c];
        y[i] = v / Li[i];
      }
      for (i = k - 1; i >= 0; --i) {
        fmpc_real v = y[i];
        for (c = i + 1; c < k; ++c) v -= s->chol[c * FMPC_NZ + i] * r[c];
        r[i] = v / s->chol[i * FMPC_NZ + i];
        if (r[i] > 0 && s->lam[i] / r[i] < t1) {
          t1 = s->lam[i] / r[i];
          l = i;
        }
      }
      for (c = 0; c < FMPC_NZ; ++c) z[c] = -mj[c];
      for (i = 0; i < k; ++i) fmpc_mrow_add(s->rows[i], r[i], z);
      zn = -fmpc_dot(z, mj, FMPC_NZ);
      /* A full set spans every direction: z is 0 but for round-off, and
         only a partial step is open. */
      if (k < FMPC_NZ && zn > FMPC_PIVOT_TOL * fmpc_Mnorm2[j]) {
        t2 = (fmpc_dot(mj, s->u, FMPC_NZ) - d->v[j]) / zn;
      }
      if (l < 0 && !(t2 < 1e29f)) { /* a dual ray: infeasible */
        fmpc_qp_sorted(s);
        return 0;
      }
      t = t2 < t1 ? t2 : t1;
      if (t2 < 1e29f) {
        for (c = 0; c < FMPC_NZ; ++c) s->u[c] += t * z[c];
      }
      for (i = 0; i < k; ++i) s->lam[i] -= t * r[i];
      lamj += t;
      if (t2 <= t1) {
        /* Full step: j joins the working set, its row of the factor the y
           solved for and the pivot zn. */
        for (c = 0; c < k; ++c) s->chol[k * FMPC_NZ + c] = y[c];
        s->chol[k * FMPC_NZ + k] = FMPC_SQRT(zn);
        s->rows[k] = (uint8_t)j;
        s->lam[k] = lamj;
        s->k = k + 1;
        break;
      }
      /* Partial step: the blocking row l leaves. */
      fmpc_chol_remove(s, l);
    }
  }
  fmpc_qp_sorted(s);
  return -1;
}

/* The solve above, its last iteration's mark ended on every way out. */
static int fmpc_qp(fmpc_rhs* d, fmpc_kkt* s, int warm, int32_t* left) {
  const int r = fmpc_dual_qp(d, s, warm, left);
  FMPC_MARK(FMPC_STEP_QP_ITERATION, 0);
  return r;
}
)C";
