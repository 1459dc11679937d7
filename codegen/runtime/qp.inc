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

/* The QP's loops over its working rows run to FMPC_QP_N: its factor is
   kept at its full size, the rows past the working set as the identity's
   (their y, r and multipliers 0: each adds or subtracts an exact 0), so
   that for a small problem the loops have fixed bounds and GCC unrolls them
   (session 31: a step's two triangular solves took about 690 instructions
   looped to k). Every sum runs in the order of the loops to k, so each
   result is theirs to the bit. A larger problem loops to k. */
#define FMPC_QP_N (FMPC_NZ <= 12 ? FMPC_NZ : k)

/* Removes working row l of the solve's k rows: its row of the Cholesky
   factor L goes, and Givens rotations on columns (i, i + 1) make the rows
   after it lower triangular again (a row's removal never makes a pivot
   smaller, so no test is needed), O(k^2) where a new factorisation is
   O(k^3); row k - 1 becomes the identity's. */
static void fmpc_qp_remove(fmpc_real* L, uint8_t* rows, fmpc_real* lam, int k, int l) {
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
    rows[r] = rows[r + 1];
    lam[r] = lam[r + 1];
  }
  for (c = 0; c < FMPC_NZ; ++c) L[(k - 1) * FMPC_NZ + c] = 0;
  L[(k - 1) * FMPC_NZ + k - 1] = 1;
  lam[k - 1] = 0;
}

/* The solve's working set, kept in the order its rows entered, sorted with
   its multipliers for the callers (fmpc_find, the moves). s->chol is not
   the solve's factor: a caller that solves with the set factors it. */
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

/* A step's solves by the factor L of the k working rows: y = L^-1 M_W M_j'
   (the new row of the factor), r = L'^-1 y (the multipliers' direction),
   and the blocking row: the working row l whose multiplier reaches 0 first
   along r, at step *t1 (-1 and 1e30 when none). */
static int fmpc_qp_solves(const fmpc_real* L, const uint8_t* rows, const fmpc_real* lam, int k,
                          int j, fmpc_real* y, fmpc_real* r, fmpc_real* t1) {
  const fmpc_real* wj = &fmpc_W[j * FMPC_M];
  int i, c, l = -1;
  FMPC_UNROLL
  for (i = 0; i < FMPC_QP_N; ++i) {
    const fmpc_real* Li = &L[i * FMPC_NZ];
    fmpc_real v = i < k ? wj[rows[i]] : 0;
    FMPC_UNROLL
    for (c = 0; c < i; ++c) v -= Li[c] * y[c];
    y[i] = v / Li[i];
  }
  *t1 = 1e30f;
  FMPC_UNROLL
  for (i = FMPC_QP_N - 1; i >= 0; --i) {
    fmpc_real v = y[i];
    FMPC_UNROLL
    for (c = i + 1; c < FMPC_QP_N; ++c) v -= L[c * FMPC_NZ + i] * r[c];
    r[i] = v / L[i * FMPC_NZ + i];
    if (r[i] > 0 && lam[i] / r[i] < *t1) {
      *t1 = lam[i] / r[i];
      l = i;
    }
  }
  return l;
}

/* The solve's own copy of the start's k = s->k rows, at full size: the
   factor L with the identity's rows past the set, its rows and
   multipliers, 0 past the set, as y and r are. */
static void fmpc_qp_padded(const fmpc_kkt* s, fmpc_real* L, uint8_t* rows, fmpc_real* lam,
                           fmpc_real* y, fmpc_real* r) {
  int i, c;
  for (i = 0; i < FMPC_NZ * FMPC_NZ; ++i) L[i] = 0;
  for (i = 0; i < FMPC_NZ; ++i) {
    L[i * FMPC_NZ + i] = 1;
    rows[i] = 0;
    lam[i] = 0;
    y[i] = 0;
    r[i] = 0;
  }
  for (i = 0; i < s->k; ++i) {
    for (c = 0; c <= i; ++c) L[i * FMPC_NZ + c] = s->chol[i * FMPC_NZ + c];
    rows[i] = s->rows[i];
    lam[i] = s->lam[i];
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
  fmpc_real L[FMPC_NZ * FMPC_NZ], lam[FMPC_NZ], y[FMPC_NZ], r[FMPC_NZ], z[FMPC_NZ], mj[FMPC_NZ];
  fmpc_real* u = s->u;
  uint8_t rows[FMPC_NZ];
  int it, i, c, k, status = -1;
  if (!(FMPC_QP_WARM && warm && fmpc_dual_start(s, d, left))) {
    s->k = 0;
    for (c = 0; c < FMPC_NZ; ++c) u[c] = 0;
  }
  k = s->k;
  fmpc_qp_padded(s, L, rows, lam, y, r);
  fmpc_d_all(d);
  FMPC_MARK(FMPC_STEP_QP_ITERATION, 1);
  if (!fmpc_spend(left, FMPC_COST_QP_ITERATION)) goto done;
  for (it = 0; it < FMPC_MAX_QP_ITER; ++it) {
    fmpc_real most = FMPC_PRIMAL_TOL, lamj = 0;
    const int j = fmpc_qp_scan(u, d->v, &most);
    if (j < 0) {
      status = 1;
      break;
    }
    for (c = 0; c < FMPC_NZ; ++c) mj[c] = 0;
    fmpc_mrow_add(j, 1, mj);
    for (; it < FMPC_MAX_QP_ITER; ++it) {
      /* n = -M_j'; r = (N'N)^{-1} N'n = (M_W M_W')^{-1} M_W M_j', by the
         factor L: y = L^{-1} M_W M_j', r = L'^{-1} y; z = n - N r. */
      fmpc_real zn, t1, t2 = 1e30f, t;
      int l;
      FMPC_MARK(FMPC_STEP_QP_ITERATION, 2);
      if (!fmpc_spend(left, FMPC_COST_QP_ITERATION)) goto done;
      l = fmpc_qp_solves(L, rows, lam, k, j, y, r, &t1);
      for (c = 0; c < FMPC_NZ; ++c) z[c] = -mj[c];
      for (i = 0; i < k; ++i) fmpc_mrow_add(rows[i], r[i], z);
      zn = -fmpc_dot(z, mj, FMPC_NZ);
      /* A full set spans every direction: z is 0 but for round-off, and
         only a partial step is open. */
      if (k < FMPC_NZ && zn > FMPC_PIVOT_TOL * fmpc_Mnorm2[j]) {
        t2 = (fmpc_dot(mj, u, FMPC_NZ) - d->v[j]) / zn;
      }
      if (l < 0 && !(t2 < 1e29f)) { /* a dual ray: infeasible */
        status = 0;
        goto done;
      }
      t = t2 < t1 ? t2 : t1;
      if (t2 < 1e29f) {
        FMPC_UNROLL
        for (c = 0; c < FMPC_NZ; ++c) u[c] += t * z[c];
      }
      FMPC_UNROLL
      for (i = 0; i < FMPC_QP_N; ++i) lam[i] -= t * r[i];
      lamj += t;
      if (t2 <= t1) {
        /* Full step: j joins the working set, its row of the factor the y
           solved for and the pivot zn. */
        for (c = 0; c < k; ++c) L[k * FMPC_NZ + c] = y[c];
        L[k * FMPC_NZ + k] = FMPC_SQRT(zn);
        rows[k] = (uint8_t)j;
        lam[k] = lamj;
        ++k;
        break;
      }
      /* Partial step: the blocking row l leaves. */
      fmpc_qp_remove(L, rows, lam, k, l);
      --k;
    }
  }
done:
  s->k = k;
  for (i = 0; i < k; ++i) {
    s->rows[i] = rows[i];
    s->lam[i] = lam[i];
  }
  fmpc_qp_sorted(s);
  return status;
}

/* The solve above, its last iteration's mark ended on every way out. */
static int fmpc_qp(fmpc_rhs* d, fmpc_kkt* s, int warm, int32_t* left) {
  const int r = fmpc_dual_qp(d, s, warm, left);
  FMPC_MARK(FMPC_STEP_QP_ITERATION, 0);
  return r;
}
)C";
