// The fixed part of the exported C controller (after the generated tables),
// as a raw string: codegen/c_export.cpp writes it into flatmpc_controller.c.
// C99, no heap, no recursion, no mutable globals; everything lives on the
// caller's stack (about 2 KiB for Np = 3 in double).
//
// Method (docs/embedded.md). A region is stored as its active set A and its
// facet row ids. At a state x the KKT system of A in least-distance form,
//   u = -M_A' lam,  (M_A M_A') lam = -d_A(x),  d(x) = w + D x,
// gives the multipliers and the plan; x is in the region when every facet
// row holds: lam_j >= 0 for a facet j in A, M_j u <= d_j for the others, and
// the rows of X. Point location walks from the hint (or the seed grid's
// region) across the most violated facet: the region across is the walk's
// exception for that facet, else the one the move rule names (drop j if
// active, else add it), found by binary search in the table of active masks;
// where the walk would go back, the regions two rows away are tried. If the
// walk fails, a region it tried may hold x within FMPC_LOOSE_TOL; else a
// dual active-set solve of the QP names the optimal active set, and it and
// the sets near it are tested. The answer is the region found holding x,
// else the least violated region tried within FMPC_LOOSE_TOL, else the
// walk along a segment's, else FMPC_OUTSIDE.
static const char* const kCRuntime = R"C(
/* ---- fixed code: point location and the law (flatmpc export) ---- */
/* The loop limits FMPC_MAX_* and FMPC_NEAREST are written above from
   codegen/worst_case.hpp, which states the bound they give. */


typedef struct {
  int32_t k;                              /* active rows */
  uint8_t rows[FMPC_NZ];                  /* sorted row ids (< FMPC_M) */
  fmpc_real chol[FMPC_NZ * FMPC_NZ];      /* Cholesky factor of M_A M_A' */
  fmpc_real lam[FMPC_NZ];
  fmpc_real u[FMPC_NZ];
} fmpc_kkt;

static fmpc_real fmpc_dot(const fmpc_real* a, const fmpc_real* b, int n) {
  fmpc_real s = 0;
  int i;
  for (i = 0; i < n; ++i) s += a[i] * b[i];
  return s;
}

static fmpc_real fmpc_dot6(const fmpc_real* a, const fmpc_real* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5];
}

/* Row i of M times v, and v += a times row i, over the row's nonzeros
   (fmpc_Mfirst): the zeros skipped, every sum is the dense product's. */
static fmpc_real fmpc_mrow_dot(int i, const fmpc_real* v) {
  fmpc_real s = 0;
  int p;
  for (p = fmpc_Mfirst[i]; p < fmpc_Mfirst[i + 1]; ++p) s += fmpc_Mval[p] * v[fmpc_Mcol[p]];
  return s;
}

static void fmpc_mrow_sub(int i, fmpc_real a, fmpc_real* v) {
  int p;
  for (p = fmpc_Mfirst[i]; p < fmpc_Mfirst[i + 1]; ++p) v[fmpc_Mcol[p]] -= a * fmpc_Mval[p];
}

static void fmpc_mrow_add(int i, fmpc_real a, fmpc_real* v) {
  int p;
  for (p = fmpc_Mfirst[i]; p < fmpc_Mfirst[i + 1]; ++p) v[fmpc_Mcol[p]] += a * fmpc_Mval[p];
}

/* The right-hand sides d(x) = w + D x, each computed when first needed (a
   region needs its active and facet rows: about a third of them). */
typedef struct {
  const fmpc_real* x;
  fmpc_real v[FMPC_M];
  uint8_t known[FMPC_M];
} fmpc_rhs;

static void fmpc_rhs_at(fmpc_rhs* d, const fmpc_real* x) {
  int i;
  d->x = x;
  for (i = 0; i < FMPC_M; ++i) d->known[i] = 0;
}

static fmpc_real fmpc_d(fmpc_rhs* d, int j) {
  if (!d->known[j]) {
    d->v[j] = fmpc_w[j] + fmpc_dot6(&fmpc_D[j * 6], d->x);
    d->known[j] = 1;
  }
  return d->v[j];
}

/* Factors the Gram matrix of the rows in s->rows; 0 when they are dependent. */
static int fmpc_factor(fmpc_kkt* s) {
  int i, j, l;
  const int k = s->k;
  for (i = 0; i < k; ++i) {
    for (j = 0; j <= i; ++j) {
      fmpc_real v = fmpc_W[s->rows[i] * FMPC_M + s->rows[j]];
      for (l = 0; l < j; ++l) v -= s->chol[i * FMPC_NZ + l] * s->chol[j * FMPC_NZ + l];
      if (i == j) {
        if (!(v > FMPC_PIVOT_TOL * fmpc_Mnorm2[s->rows[i]])) return 0;
        s->chol[i * FMPC_NZ + i] = FMPC_SQRT(v);
      } else {
        s->chol[i * FMPC_NZ + j] = v / s->chol[j * FMPC_NZ + j];
      }
    }
  }
  return 1;
}

/* Solves (L L') y = r in place (length s->k). Each entry is summed in a
   local: r may alias nothing here, but the compiler cannot know, and stored
   it back at every step. */
static void fmpc_chol_solve(const fmpc_kkt* s, fmpc_real* r) {
  int i, l;
  const int k = s->k;
  for (i = 0; i < k; ++i) {
    fmpc_real v = r[i];
    for (l = 0; l < i; ++l) v -= s->chol[i * FMPC_NZ + l] * r[l];
    r[i] = v / s->chol[i * FMPC_NZ + i];
  }
  for (i = k - 1; i >= 0; --i) {
    fmpc_real v = r[i];
    for (l = i + 1; l < k; ++l) v -= s->chol[l * FMPC_NZ + i] * r[l];
    r[i] = v / s->chol[i * FMPC_NZ + i];
  }
}

/* (M_A u)_i for u = -M_A' lam, from the Gram table W = M M'. */
static fmpc_real fmpc_row_times_u(const fmpc_kkt* s, int j) {
  const fmpc_real* w = &fmpc_W[j * FMPC_M];
  fmpc_real v = 0;
  int i;
  for (i = 0; i < s->k; ++i) v -= s->lam[i] * w[s->rows[i]];
  return v;
}

/* Refines the multipliers of s from the residual of M_A u = d_A (steps
   times). The residual comes from u itself (rows of M), not from the rounded
   Gram table: the plan is formed from u, and in float the two differ by more
   than an ill-conditioned set tolerates. */
static void fmpc_kkt_refine(fmpc_kkt* s, fmpc_rhs* d, int steps) {
  fmpc_real e[FMPC_NZ];
  int i, c, step;
  for (step = 0; step < steps; ++step) {
    for (c = 0; c < FMPC_NZ; ++c) s->u[c] = 0;
    for (i = 0; i < s->k; ++i) fmpc_mrow_sub(s->rows[i], s->lam[i], s->u);
    for (i = 0; i < s->k; ++i) e[i] = fmpc_mrow_dot(s->rows[i], s->u) - fmpc_d(d, s->rows[i]);
    fmpc_chol_solve(s, e);
    for (i = 0; i < s->k; ++i) s->lam[i] += e[i];
  }
}

/* The multipliers of the active set in s->rows at d (the plan follows from
   them: u = -M_A' lam), refined refine times; 0 when dependent. */
static int fmpc_kkt_solve(fmpc_kkt* s, fmpc_rhs* d, int refine) {
  int i;
  if (!fmpc_factor(s)) return 0;
  for (i = 0; i < s->k; ++i) s->lam[i] = -fmpc_d(d, s->rows[i]);
  fmpc_chol_solve(s, s->lam);
  fmpc_kkt_refine(s, d, refine);
  return 1;
}

/* Region r's record: a mask of its active rows (FMPC_ABYTES bytes; row j
   is bit j % 8 of byte j / 8), then a mask of its facet rows (FMPC_FBYTES
   bytes; ids >= FMPC_M are rows of X). Fixed size: found by an index. */
static const uint8_t* fmpc_record(int32_t r) { return &fmpc_regions[r * FMPC_REC]; }

/* The rows set in a mask of n bytes, ascending; their number. Each set bit
   costs one step: the lowest is found by table (fmpc_ctz8) and cleared. */
static int fmpc_rows_of(const uint8_t* mask, int n, uint8_t* out) {
  int i, k = 0;
  for (i = 0; i < n; ++i) {
    unsigned v = mask[i];
    while (v) {
      out[k++] = (uint8_t)(8 * i + fmpc_ctz8[v]);
      v &= v - 1u;
    }
  }
  return k;
}

/* The region with this mask of active rows, or -1: binary search in
   fmpc_by_mask, the regions ordered by their active masks read as numbers
   (the highest byte first). */
#if FMPC_ABYTES >= 4
/* The 4 bytes at p as a little-endian number (compilers make it one load). */
static uint32_t fmpc_word(const uint8_t* p) {
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
#endif

/* Two active masks compared as numbers, the highest byte first: < 0, 0 or
   > 0. By 4-byte words from the top (the last one may overlap the one
   compared before it, whose bytes are then equal): the subset search looks
   up hundreds of sets, and a byte at a time this was a seventh of its cost. */
static int fmpc_mask_cmp(const uint8_t* a, const uint8_t* q) {
#if FMPC_ABYTES >= 4
  int at = FMPC_ABYTES - 4;
  for (;;) {
    const uint32_t x = fmpc_word(a + at), y = fmpc_word(q + at);
    if (x != y) return x < y ? -1 : 1;
    if (at == 0) return 0;
    at = at >= 4 ? at - 4 : 0;
  }
#else
  int i;
  for (i = FMPC_ABYTES - 1; i > 0 && a[i] == q[i]; --i) {
  }
  return a[i] == q[i] ? 0 : (a[i] < q[i] ? -1 : 1);
#endif
}

static int32_t fmpc_find_mask(const uint8_t* q) {
  int32_t lo = 0, hi = FMPC_REGIONS - 1;
  while (lo <= hi) {
    const int32_t mid = lo + (hi - lo) / 2;
    const int c = fmpc_mask_cmp(fmpc_record(fmpc_by_mask[mid]), q);
    if (c == 0) return fmpc_by_mask[mid];
    if (c < 0) lo = mid + 1; else hi = mid - 1;
  }
  return -1;
}

/* The region with this active set (sorted rows), or -1. */
static int32_t fmpc_find(const uint8_t* rows, int k) {
  uint8_t q[FMPC_ABYTES];
  int i;
  for (i = 0; i < FMPC_ABYTES; ++i) q[i] = 0;
  for (i = 0; i < k; ++i) q[rows[i] / 8] |= (uint8_t)(1u << (rows[i] % 8));
  return fmpc_find_mask(q);
}

/* Facet row j's violation at the KKT point in s (a scaled distance: the
   row of X, the multiplier of an active row, or the slack of another);
   *pos walks s->rows, so the rows must come in ascending order. */
static fmpc_real fmpc_facet_value(const fmpc_kkt* s, int j, const fmpc_real* x, fmpc_rhs* d,
                                  int* pos) {
  if (j >= FMPC_M) {
    /* X is a box: row j - FMPC_M is sign * x[axis] <= Xh. */
    return fmpc_Xsign[j - FMPC_M] * x[fmpc_Xaxis[j - FMPC_M]] - fmpc_Xh[j - FMPC_M];
  }
  /* Facets and active rows are both ascending: merge (*pos walks s->rows). */
  while (*pos < s->k && s->rows[*pos] < j) ++*pos;
  return *pos < s->k && s->rows[*pos] == j
             ? -s->lam[*pos] * fmpc_Mnorm[j]
             : (fmpc_row_times_u(s, j) - fmpc_d(d, j)) / fmpc_Mnorm[j];
}

/* The largest violation of the facets (nf rows) at the KKT point in s
   (scaled distances), and the facet attaining it. */
static fmpc_real fmpc_facet_top(const fmpc_kkt* s, const uint8_t* facet, int nf,
                                const fmpc_real* x, fmpc_rhs* d, int* worst) {
  fmpc_real top = -1e30f;
  int f, pos = 0;
  *worst = -1;
  for (f = 0; f < nf; ++f) {
    const int j = facet[f];
    fmpc_real v;
    /* fmpc_facet_value's, written out: the walk's hot loop (called, it
       cost a region test a tenth more). */
    if (j >= FMPC_M) {
      v = fmpc_Xsign[j - FMPC_M] * x[fmpc_Xaxis[j - FMPC_M]] - fmpc_Xh[j - FMPC_M];
    } else {
      while (pos < s->k && s->rows[pos] < j) ++pos;
      v = pos < s->k && s->rows[pos] == j
              ? -s->lam[pos] * fmpc_Mnorm[j]
              : (fmpc_row_times_u(s, j) - fmpc_d(d, j)) / fmpc_Mnorm[j];
    }
    if (v > top) {
      top = v;
      *worst = j;
    }
  }
  return top;
}

/* The largest violation of region r's facets at x (scaled distances) and
   the facet attaining it; a large value when its active set fails. With
   steer, a region violated by more than FMPC_STEER_TOL before refinement is
   left at that (a walk step only needs the facet to cross: refinement
   moves a violation by far less), and the KKT point in s is unrefined; one
   inside by more than that is refined without testing its facets again. */
static fmpc_real fmpc_violation(int32_t r, const fmpc_real* x, fmpc_rhs* d, fmpc_kkt* s,
                                int* worst, int steer) {
  const uint8_t* rec = fmpc_record(r);
  uint8_t facet[8 * FMPC_FBYTES];
  int nf;
  fmpc_real top;
  *worst = -1;
  if (r == FMPC_HUB) {
    /* No active row: u = 0 exactly, and each facet value is a row in x.
       The rows of X are left out: the search's x is clipped into X. */
    int f, c;
    top = -1e30f;
    s->k = 0;
    for (c = 0; c < FMPC_NZ; ++c) s->u[c] = 0;
    for (f = 0; f < FMPC_HUB_ROWS; ++f) {
      const fmpc_real v = fmpc_dot6(&fmpc_hub_a[f * 6], x) + fmpc_hub_b[f];
      if (v > top) {
        top = v;
        *worst = fmpc_hub_row[f];
      }
    }
    /* a x + b rounds otherwise than the KKT test's (0 - d_j) / |M_j|: near
       0, where holding x is decided, the rows are computed as
       fmpc_facet_top does (d holds x, as there), so that both tests decide
       alike (at a state on a facet one gave 0, the other 1e-13). */
    if (top > -FMPC_HUB_BAND && top < FMPC_HUB_BAND) {
      top = -1e30f;
      for (f = 0; f < FMPC_HUB_ROWS; ++f) {
        const int j = fmpc_hub_row[f];
        const fmpc_real v = (0 - fmpc_d(d, j)) / fmpc_Mnorm[j];
        if (v > top) {
          top = v;
          *worst = j;
        }
      }
    }
    return top;
  }
  nf = fmpc_rows_of(rec + FMPC_ABYTES, FMPC_FBYTES, facet);
  s->k = fmpc_rows_of(rec, FMPC_ABYTES, s->rows);
  if (!fmpc_kkt_solve(s, d, steer ? 0 : FMPC_REFINE)) return 1e30f;
  top = fmpc_facet_top(s, facet, nf, x, d, worst);
  if (!steer || top > FMPC_STEER_TOL) return top;
  fmpc_kkt_refine(s, d, FMPC_REFINE);
  /* Inside by more than refinement can move: refined only for the answer. */
  if (top < -FMPC_STEER_TOL) return top;
  return fmpc_facet_top(s, facet, nf, x, d, worst);
}

/* max over region r's facets of its half-space row as the library stores
   it (unit normal in x): the distance-like violation the loose answer is
   chosen by. Precondition: s holds r's KKT point (fmpc_violation). */
static fmpc_real fmpc_scaled_violation(int32_t r, const fmpc_real* x, fmpc_rhs* d,
                                       const fmpc_kkt* s) {
  fmpc_real P[FMPC_NZ * 6], col[FMPC_NZ];
  uint8_t facet[8 * FMPC_FBYTES];
  const int nf = fmpc_rows_of(fmpc_record(r) + FMPC_ABYTES, FMPC_FBYTES, facet);
  fmpc_real top = -1e30f;
  int f, i, c;
  /* P = (M_A M_A')^-1 D_A: lambda(x) = -P x - const, so row i of P is the
     gradient of -lambda_i. */
  for (c = 0; c < 6; ++c) {
    for (i = 0; i < s->k; ++i) col[i] = fmpc_D[s->rows[i] * 6 + c];
    fmpc_chol_solve(s, col);
    for (i = 0; i < s->k; ++i) P[i * 6 + c] = col[i];
  }
  for (f = 0; f < nf; ++f) {
    const int j = facet[f];
    fmpc_real v, grad[6], n2 = 0;
    int pos = -1;
    if (j >= FMPC_M) {
      v = fmpc_Xsign[j - FMPC_M] * x[fmpc_Xaxis[j - FMPC_M]] - fmpc_Xh[j - FMPC_M];
      if (v > top) top = v;
      continue;
    }
    for (i = 0; i < s->k; ++i) {
      if (s->rows[i] == j) pos = i;
    }
    if (pos >= 0) {
      v = -s->lam[pos];
      for (c = 0; c < 6; ++c) grad[c] = P[pos * 6 + c];
    } else {
      /* -slack_j = M_j u - d_j with u = -M_A' lambda: gradient
         (M_j M_A') P - D_j. */
      const fmpc_real* w = &fmpc_W[j * FMPC_M];
      v = fmpc_row_times_u(s, j) - fmpc_d(d, j);
      for (c = 0; c < 6; ++c) {
        grad[c] = -fmpc_D[j * 6 + c];
        for (i = 0; i < s->k; ++i) grad[c] += w[s->rows[i]] * P[i * 6 + c];
      }
    }
    for (c = 0; c < 6; ++c) n2 += grad[c] * grad[c];
    if (!(n2 > 0)) continue; /* a row constant in x is no facet */
    v /= FMPC_SQRT(n2);
    if (v > top) top = v;
  }
  return top;
}

/* The region whose active set is the set in s without row drop (-1: none)
   and with row add (-1: none), or -1 when no region has that set. */
static int32_t fmpc_moved(const fmpc_kkt* s, int drop, int add) {
  uint8_t rows[FMPC_NZ + 1];
  int i, k = 0;
  for (i = 0; i < s->k; ++i) {
    if (s->rows[i] == drop) continue;
    if (add >= 0 && s->rows[i] > add) {
      rows[k++] = (uint8_t)add;
      add = -1;
    }
    rows[k++] = s->rows[i];
  }
  if (add >= 0) rows[k++] = (uint8_t)add;
  if (k > FMPC_NZ) return -1;
  return fmpc_find(rows, k);
}

/* The region across facet row j of region r (its active set in s): the
   walk's exception for (r, j) when there is one (in r's own run), else the
   builder's move rule: drop j when active, else add it, else (with the swap
   search, when the budget left out part of the exceptions) swap it for an
   active row. -1 when none is a region. */
static int32_t fmpc_across(int32_t region, const fmpc_kkt* s, int j) {
  const uint32_t block = (uint32_t)region / FMPC_EXC_BLOCK;
  uint32_t e = fmpc_exc_base[block] + fmpc_exc_offset[region];
  const uint32_t end = ((uint32_t)region + 1u) % FMPC_EXC_BLOCK
                           ? fmpc_exc_base[block] + fmpc_exc_offset[region + 1]
                           : fmpc_exc_base[block + 1];
  int i;
  if (j < 0 || j >= FMPC_M) return -1;
  /* The region's own run of exceptions (a few at most), rows ascending. */
  for (; e < end && fmpc_exc_row[e] <= j; ++e) {
    if (fmpc_exc_row[e] == j) return fmpc_exc_across[e];
  }
  for (i = 0; i < s->k; ++i) {
    if (s->rows[i] == j) return fmpc_moved(s, j, -1);
  }
#if FMPC_SWAP_SEARCH
  {
    int32_t r = fmpc_moved(s, -1, j);
    for (i = 0; i < s->k && r < 0; ++i) r = fmpc_moved(s, s->rows[i], j);
    return r;
  }
#else
  return fmpc_moved(s, -1, j);
#endif
}

/* A start for the dual active-set solve from the active set in s (a region
   near x, its multipliers at x solved): the rows with a negative multiplier
   leave, the most negative first, until the rest have none; then u is the
   least-norm point of M_A u = d_A, which with multipliers >= 0 solves the
   subproblem of those rows, as the method's every step does. 0 (a cold
   start) where a set is dependent. */
static int fmpc_dual_start(fmpc_kkt* s, fmpc_rhs* d) {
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
    if (!fmpc_kkt_solve(s, d, 0)) return 0;
  }
  for (c = 0; c < FMPC_NZ; ++c) s->u[c] = 0;
  for (i = 0; i < s->k; ++i) fmpc_mrow_sub(s->rows[i], s->lam[i], s->u);
  return 1;
}

/* Dual active-set (Goldfarb-Idnani) solve of min |u|^2/2 s.t. M u <= d, the
   QP in least-distance form. 1: optimal (working set in s); 0: infeasible;
   -1: out of iterations. */
static int fmpc_qp(fmpc_rhs* d, fmpc_kkt* s, int warm) {
  fmpc_real r[FMPC_NZ], z[FMPC_NZ], mj[FMPC_NZ], lamj;
  int it, i, c;
  if (!(FMPC_QP_WARM && warm && fmpc_dual_start(s, d))) {
    s->k = 0;
    for (c = 0; c < FMPC_NZ; ++c) s->u[c] = 0;
  }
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
}

/* The regions tried that came closest to holding x (smallest raw
   violation), for the loose answer. */
typedef struct {
  int32_t n;
  int32_t region[FMPC_NEAREST];
  fmpc_real raw[FMPC_NEAREST];
} fmpc_nearest;

static void fmpc_offer(fmpc_nearest* near, int32_t r, fmpc_real raw) {
  int i, at;
  for (i = 0; i < near->n; ++i) {
    if (near->region[i] == r) return;
  }
  if (near->n < FMPC_NEAREST) {
    at = near->n++;
  } else {
    at = 0;
    for (i = 1; i < near->n; ++i) {
      if (near->raw[i] > near->raw[at]) at = i;
    }
    if (!(raw < near->raw[at])) return;
  }
  near->region[at] = r;
  near->raw[at] = raw;
}

/* The walk went back and forth over facet row j of region r (active set
   in s): the facet is shared with several regions, and the one named across
   is not on x's side. The regions two rows away across it (r's set with j
   and one more of its active or facet rows toggled, at most FMPC_NZ active;
   at most FMPC_MAX_DETOUR_TESTS regions) are tried: the one holding x (its KKT point in *sp, *holds set), else the
   least violated one to walk on from (not r or avoid), else -1. */
static int32_t fmpc_two_row_move(int32_t r, const fmpc_kkt* s, int j, const fmpc_real* x,
                                 fmpc_rhs* d, int32_t avoid, fmpc_nearest* near, fmpc_kkt* sp,
                                 int* holds) {
  const uint8_t* rec = fmpc_record(r);
  uint8_t other[8 * FMPC_FBYTES + FMPC_NZ], q[FMPC_ABYTES];
  fmpc_kkt t;
  fmpc_real best = 1e30f;
  int32_t best_r = -1;
  int n = fmpc_rows_of(rec + FMPC_ABYTES, FMPC_FBYTES, other), i, l, worst, tests = 0;
  for (i = 0; i < s->k; ++i) other[n++] = s->rows[i];
  *holds = 0;
  for (i = 0; i < n && tests < FMPC_MAX_DETOUR_TESTS; ++i) {
    const int o = other[i];
    int32_t cand;
    int k = 0;
    fmpc_real v;
    if (o == j || o >= FMPC_M) continue;
    for (l = 0; l < FMPC_ABYTES; ++l) q[l] = rec[l];
    q[j / 8] ^= (uint8_t)(1u << (j % 8));
    q[o / 8] ^= (uint8_t)(1u << (o % 8));
    for (l = 0; l < FMPC_ABYTES; ++l) {
      unsigned b = q[l];
      for (; b; b &= b - 1u) ++k;
    }
    if (k > FMPC_NZ) continue;
    cand = fmpc_find_mask(q);
    if (cand < 0 || cand == avoid) continue;
    ++tests;
    v = fmpc_violation(cand, x, d, &t, &worst, 1);
    if (v <= FMPC_HOLD_TOL) {
      *sp = t;
      *holds = 1;
      return cand;
    }
    fmpc_offer(near, cand, v);
    if (v < best) {
      best = v;
      best_r = cand;
    }
  }
  return best_r;
}

/* The region holding x (exactly, else the least violated within
   FMPC_LOOSE_TOL), its KKT point in s; -1 when none. d = w + D x. */
/* At a degenerate optimum (more rows tight than independent ones, as
   where four facets of S_v meet) several active sets satisfy the KKT
   conditions, and the builder kept one of them: a subset of the rows tight
   at the QP's optimum *opt. They are tried in turn, the QP's own set first,
   then those with at most FMPC_MAX_FLIPS of its rows flipped (299 sets for
   12 tight rows and 3 flips, where every subset is 4,096), at most
   FMPC_MAX_SUBSET_TESTS of them stored regions, each tested. The region that
   holds x exactly, its KKT point in *sp; else -1, the others offered to
   near. */
static int32_t fmpc_degenerate_sets(const fmpc_kkt* opt, const fmpc_real* x, fmpc_rhs* d,
                                    fmpc_nearest* near, fmpc_kkt* sp) {
  fmpc_kkt s;
  int i, worst, tests = 0;
  uint8_t tight[FMPC_MAX_TIGHT];
  int nt = 0, flips;
  uint32_t mask;
  uint8_t in_opt[FMPC_MAX_TIGHT]; /* tight row i is in the QP's own set */
  for (i = 0; i < FMPC_M && nt < FMPC_MAX_TIGHT; ++i) {
    const fmpc_real slack =
        (fmpc_d(d, i) - fmpc_mrow_dot(i, opt->u)) / fmpc_Mnorm[i];
    if (slack <= FMPC_TIGHT_TOL) tight[nt++] = (uint8_t)i;
  }
  for (i = 0; i < nt; ++i) {
    int l;
    in_opt[i] = 0;
    for (l = 0; l < opt->k; ++l) in_opt[i] |= opt->rows[l] == tight[i];
  }
  /* Fewest flips first: the kept set is most often the QP's own or one or
     two rows away from it, and each set found costs a KKT solve. Each
     count of flips visits its masks in increasing order by Gosper's rule
     (the next larger number with as many bits set). */
  for (flips = 0; flips <= nt && flips <= FMPC_MAX_FLIPS; ++flips)
  for (mask = (1u << flips) - 1u; mask < (1u << nt);
       mask = mask ? ((((mask + (mask & (0u - mask))) ^ mask) >> 2) / (mask & (0u - mask))) |
                         (mask + (mask & (0u - mask)))
                   : (1u << nt)) {
    uint8_t rows[FMPC_MAX_TIGHT];
    int k = 0;
    int32_t cand;
    fmpc_real v;
    for (i = 0; i < nt; ++i) {
      /* mask 0 is the QP's own set; other masks flip rows of it. */
      if (((mask >> i) & 1u) ? !in_opt[i] : in_opt[i]) rows[k++] = tight[i];
    }
    if (k > FMPC_NZ) continue;
    cand = fmpc_find(rows, k);
    if (cand < 0) continue;
    if (tests == FMPC_MAX_SUBSET_TESTS) return -1;
    ++tests;
    v = fmpc_violation(cand, x, d, &s, &worst, 0);
    if (v <= FMPC_HOLD_TOL) {
      *sp = s;
      return cand;
    }
    fmpc_offer(near, cand, v);
  }
  return -1;
}

/* The walk from region r across the most violated facet (at most
   FMPC_MAX_WALK steps and FMPC_MAX_DETOURS detours): the region that holds
   x, its KKT point in *sp; -1 when the walk fails, the regions it tried
   offered to near. */
static int32_t fmpc_walk(int32_t r, const fmpc_real* x, fmpc_rhs* d, fmpc_nearest* near,
                         fmpc_kkt* sp) {
  fmpc_kkt s;
  int32_t prev = -1;
  int step, worst, detours = 0;
  int32_t seen_r[FMPC_MAX_WALK], seen_prev[FMPC_MAX_WALK];
  uint8_t seen_detours[FMPC_MAX_WALK];
  for (step = 0; step < FMPC_MAX_WALK && r >= 0; ++step) {
    fmpc_real v;
    int32_t next;
    int k, again = 0;
    /* A walk's next step depends on x, r, the region it came from and the
       detours taken only, so a state seen before is a loop: from there the
       walk repeats itself (offering nothing new) until its limit. */
    for (k = 0; k < step; ++k) {
      again |= seen_r[k] == r && seen_prev[k] == prev && seen_detours[k] == detours;
    }
    if (again) break;
    seen_r[step] = r;
    seen_prev[step] = prev;
    seen_detours[step] = (uint8_t)detours;
    v = fmpc_violation(r, x, d, &s, &worst, 1);
    if (v <= FMPC_HOLD_TOL) {
      *sp = s;
      return r;
    }
    fmpc_offer(near, r, v);
    next = worst >= FMPC_M ? -1 : fmpc_across(r, &s, worst);
    if (next == prev && next >= 0 && detours < FMPC_MAX_DETOURS) {
      int holds;
      ++detours;
      next = fmpc_two_row_move(r, &s, worst, x, d, prev, near, sp, &holds);
      if (holds) return next;
    }
    if (next == prev) break; /* back and forth over one facet */
    prev = r;
    r = next;
  }
  return -1;
}

/* x's cell of the seed grid over X; with centre, the cell's centre too. */
static int32_t fmpc_cell_of(const fmpc_real* x, fmpc_real* centre) {
  int32_t cell = 0;
  int i;
  for (i = 0; i < 6; ++i) {
    int c = (int)((x[i] - fmpc_xlo[i]) * fmpc_grid_scale[i]);
    c = c < 0 ? 0 : (c >= FMPC_GRID ? FMPC_GRID - 1 : c);
    cell = cell * FMPC_GRID + c;
    if (centre) centre[i] = fmpc_xlo[i] + ((fmpc_real)c + (fmpc_real)0.5) / fmpc_grid_scale[i];
  }
  return cell;
}

/* The region whose centre lies beside x, to start the walk from (the small
   regions crowd near the corners of X, where the seed grid's regions are
   about ten facets away): x quantized as the exporter quantized the
   centres, one descent of the k-d tree, and the leaf's centre taken if it
   lies within FMPC_NEAR_DIST of x (in 1/256 of X's sides). -1 where none
   does, or no centre lies in x's cell of the occupancy grid (no descent):
   there, about the unconstrained region, the seed grid's start is better. */
static int32_t fmpc_near_seed(const fmpc_real* x) {
  uint16_t q[6];
  uint32_t cell = 0, node = 1, leaf;
  int32_t dist2 = 0;
  int i;
  for (i = 0; i < 6; ++i) {
    fmpc_real t = (x[i] - fmpc_xlo[i]) * fmpc_near_scale[i];
    t = t < 0 ? 0 : (t > (fmpc_real)65535 ? (fmpc_real)65535 : t);
    q[i] = (uint16_t)(t + (fmpc_real)0.5);
    cell = cell * FMPC_NEAR_OCCUPANCY + (((uint32_t)q[i] * FMPC_NEAR_OCCUPANCY) >> 16);
  }
  if (!((fmpc_near_occupied[cell >> 3] >> (cell & 7u)) & 1u)) return -1;
  for (i = 0; i < FMPC_NEAR_DEPTH; ++i) {
    node = 2u * node + (q[fmpc_near_dim[node]] >= fmpc_near_cut[node] ? 1u : 0u);
  }
  leaf = node - (1u << FMPC_NEAR_DEPTH);
  if (fmpc_near_leaf[leaf] == 0xFFFFu) return -1;
  for (i = 0; i < 6; ++i) {
    const int32_t e = (int32_t)(q[i] >> 8) - (int32_t)fmpc_near_point[6 * leaf + (uint32_t)i];
    dist2 += e * e;
  }
  return dist2 <= FMPC_NEAR_DIST * FMPC_NEAR_DIST ? (int32_t)fmpc_near_leaf[leaf] : -1;
}

/* Region r along the segment g + t (x - g), t in [0, 1]: its worst facet
   at x (at_x) and at t = ts (at_s), and where (exit, least t over the
   facets rising along the segment; 1e30 when none) and by which facet row
   (row, -1: none) the segment leaves it. Along a segment a region's facet
   values are affine (its multipliers and slacks are affine in x), so its
   values at g and at x (one factorisation, two solves) give them all.
   Leaves r's active set and its multipliers at x, unrefined, in s. */
typedef struct {
  fmpc_real at_x, at_s, exit;
  int row;
} fmpc_pass;

static fmpc_pass fmpc_segment_pass(int32_t r, const fmpc_real* g, const fmpc_real* x,
                                   fmpc_rhs* dg, fmpc_rhs* dx, fmpc_kkt* s, fmpc_real ts) {
  const uint8_t* rec = fmpc_record(r);
  uint8_t facet[8 * FMPC_FBYTES];
  fmpc_real at_g[8 * FMPC_FBYTES];
  const int nf = fmpc_rows_of(rec + FMPC_ABYTES, FMPC_FBYTES, facet);
  fmpc_pass p;
  int f, i, pos;
  p.at_x = p.at_s = -1e30f;
  p.exit = 1e30f;
  p.row = -1;
  s->k = fmpc_rows_of(rec, FMPC_ABYTES, s->rows);
  if (!fmpc_factor(s)) {
    p.at_x = p.at_s = 1e30f;
    return p;
  }
  for (i = 0; i < s->k; ++i) s->lam[i] = -fmpc_d(dg, s->rows[i]);
  fmpc_chol_solve(s, s->lam);
  for (f = 0, pos = 0; f < nf; ++f) at_g[f] = fmpc_facet_value(s, facet[f], g, dg, &pos);
  for (i = 0; i < s->k; ++i) s->lam[i] = -fmpc_d(dx, s->rows[i]);
  fmpc_chol_solve(s, s->lam);
  for (f = 0, pos = 0; f < nf; ++f) {
    const fmpc_real v = fmpc_facet_value(s, facet[f], x, dx, &pos);
    const fmpc_real at = at_g[f] + ts * (v - at_g[f]);
    if (v > p.at_x) p.at_x = v;
    if (at > p.at_s) p.at_s = at;
    if (v > at_g[f]) {
      const fmpc_real leave = -at_g[f] / (v - at_g[f]);
      if (leave < p.exit) {
        p.exit = leave;
        p.row = facet[f];
      }
    }
  }
  return p;
}

/* Where the region fmpc_across names beyond a crossing does not go on
   along the segment (a facet with several regions beyond it, or a
   crossing where more rows than the crossed one meet): the sets that
   differ from r's (in s) in rows tight at the crossing q, inactive rows
   with no slack there and active ones with no multiplier (within
   FMPC_SEG_TIGHT_TOL), every nonempty subset of at most FMPC_SEG_TIGHT of
   them toggled. The first that holds the exit point and goes on past t,
   with its pass in *out and its KKT state in *beyond; -1 when none, or when
   the walk's *passes of such sets reach FMPC_MAX_SEG_PASSES. */
static int32_t fmpc_cross_degenerate(const fmpc_kkt* s, const fmpc_real* q, const fmpc_real* g,
                                     const fmpc_real* x, fmpc_rhs* dg, fmpc_rhs* dx, fmpc_real t,
                                     fmpc_real ts, int32_t named, fmpc_kkt* beyond,
                                     fmpc_pass* out, int* passes) {
  fmpc_rhs dq;
  fmpc_kkt at = *s; /* r's set, factored by its pass: only the solve at q */
  uint8_t tight[FMPC_SEG_TIGHT], in[FMPC_M], rows[FMPC_M];
  int nt = 0, j, pos = 0, mask, b, k;
  fmpc_rhs_at(&dq, q);
  for (j = 0; j < at.k; ++j) at.lam[j] = -fmpc_d(&dq, at.rows[j]);
  fmpc_chol_solve(&at, at.lam);
  for (j = 0; j < FMPC_M; ++j) in[j] = 0;
  for (j = 0; j < at.k; ++j) in[at.rows[j]] = 1;
  for (j = 0; j < FMPC_M; ++j) {
    const fmpc_real v = fmpc_facet_value(&at, j, q, &dq, &pos);
    if (v >= -FMPC_SEG_TIGHT_TOL && v <= FMPC_SEG_TIGHT_TOL) {
      if (nt == FMPC_SEG_TIGHT) return -1; /* too degenerate: the QP decides */
      tight[nt++] = (uint8_t)j;
    }
  }
  for (mask = 1; mask < (1 << nt); ++mask) {
    int32_t c;
    for (b = 0; b < nt; ++b) in[tight[b]] ^= (uint8_t)((mask >> b) & 1);
    for (j = 0, k = 0; j < FMPC_M; ++j) {
      if (in[j]) rows[k++] = (uint8_t)j;
    }
    for (b = 0; b < nt; ++b) in[tight[b]] ^= (uint8_t)((mask >> b) & 1);
    if (k > FMPC_NZ) continue;
    c = fmpc_find(rows, k);
    if (c < 0 || c == named) continue;
    if (*passes == FMPC_MAX_SEG_PASSES) return -1;
    ++*passes;
    *out = fmpc_segment_pass(c, g, x, dg, dx, beyond, ts);
    if (out->at_s <= FMPC_SEG_TOL && out->exit > t) return c;
  }
  return -1;
}

/* The walk along a segment (the library's index/line_walk.hpp, with the
   degenerate crossings above for its hyperplane groups), the last try when
   the walk, the QP and its subset search found no region: from the centre
   of x's grid cell, which the cell's seed holds, along the segment to x,
   crossing the regions it meets in order. The region beyond a crossing is
   the one fmpc_across names, taken when it holds the exit point
   (FMPC_SEG_PUSH past the crossing, within FMPC_SEG_TOL) and the segment
   goes on inside it: each step moves forward, so the walk cannot loop, and
   a convex region meets a segment once. At most FMPC_MAX_LINE crossings;
   -1 when it gives up. Before the QP it found the region at 64 % of the
   states the facet walk failed at, but a walk of 10 to 30 crossings costs
   about what the QP does, and the rest paid both (docs/embedded.md). */
static int32_t fmpc_line_walk(const fmpc_real* x, fmpc_rhs* d, fmpc_kkt* sp) {
  fmpc_real g[6], len2 = 0, push, t = 0;
  fmpc_rhs dg;
  fmpc_kkt s, beyond;
  fmpc_pass p;
  int32_t r = fmpc_grid[fmpc_cell_of(x, g)];
  int i, step, worst, degenerate = 0, passes = 0;
  for (i = 0; i < 6; ++i) len2 += (x[i] - g[i]) * (x[i] - g[i]);
  push = len2 > 0 ? FMPC_SEG_PUSH / FMPC_SQRT(len2) : 1;
  fmpc_rhs_at(&dg, g);
  p = fmpc_segment_pass(r, g, x, &dg, d, &s, 0);
  if (p.at_s > FMPC_SEG_TOL) return -1; /* the seed does not hold the centre */
  for (step = 0;; ++step) {
    fmpc_pass q;
    int32_t next;
    fmpc_real ts;
    /* The answer is decided as the facet walk's is (refined, exact). */
    if (p.at_x <= FMPC_SEG_TOL && fmpc_violation(r, x, d, sp, &worst, 1) <= FMPC_HOLD_TOL)
      return r;
    if (p.row < 0 || p.row >= FMPC_M || step == FMPC_MAX_LINE) return -1;
    if (p.exit > t) t = p.exit;
    ts = t + push < 1 ? t + push : 1;
    next = fmpc_across(r, &s, p.row);
    if (next >= 0) q = fmpc_segment_pass(next, g, x, &dg, d, &beyond, ts);
    if (next < 0 || q.at_s > FMPC_SEG_TOL || !(q.exit > t)) {
      fmpc_real at[6];
      if (degenerate == FMPC_MAX_SEG_DEGENERATE) return -1;
      ++degenerate;
      for (i = 0; i < 6; ++i) at[i] = g[i] + t * (x[i] - g[i]);
      next = fmpc_cross_degenerate(&s, at, g, x, &dg, d, t, ts, next, &beyond, &q, &passes);
      if (next < 0) return -1;
    }
    r = next;
    p = q;
    s = beyond;
  }
}

/* fmpc_qp started from the least violated region the walk tried, its
   multipliers solved at x (the dual method from a set near the optimum
   takes a few steps, not the seven to thirty a cold start takes at the
   states where the walk fails); cold where there is none or its set is
   dependent. */
static int fmpc_qp_beside(const fmpc_nearest* near, const fmpc_real* x, fmpc_rhs* d,
                          fmpc_kkt* s) {
  int32_t from = -1;
  fmpc_real least = 1e30f;
  int i, worst;
  for (i = 0; i < near->n; ++i) {
    if (near->raw[i] < least) {
      least = near->raw[i];
      from = near->region[i];
    }
  }
  s->k = 0;
  if (from < 0 || fmpc_violation(from, x, d, s, &worst, 1) > 1e29f) return fmpc_qp(d, s, 0);
  return fmpc_qp(d, s, 1);
}

/* Of the regions tried that came nearest, those within raw_limit in the
   walk's units: the least violated in the library's units (lowest id on
   ties), that violation in *best, and, when it is within FMPC_LOOSE_TOL
   (an answer), its KKT point in *sp; -1 when none. */
static int32_t fmpc_loose(const fmpc_nearest* near, fmpc_real raw_limit, const fmpc_real* x,
                          fmpc_rhs* d, fmpc_kkt* sp, fmpc_real* best) {
  fmpc_kkt s;
  int32_t best_r = -1;
  int i, worst;
  *best = 1e30f;
  for (i = 0; i < near->n; ++i) {
    fmpc_real v;
    if (near->raw[i] > raw_limit) continue;
    if (fmpc_violation(near->region[i], x, d, &s, &worst, 0) > 1e29f) continue;
    v = fmpc_scaled_violation(near->region[i], x, d, &s);
    if (v < *best || (v == *best && near->region[i] < best_r)) {
      *best = v;
      best_r = near->region[i];
    }
  }
  if (best_r >= 0 && *best <= FMPC_LOOSE_TOL) (void)fmpc_violation(best_r, x, d, sp, &worst, 0);
  return best_r;
}

static int32_t fmpc_locate(const fmpc_real* x, fmpc_rhs* d, int32_t hint, fmpc_kkt* sp) {
  fmpc_kkt s, opt;
  fmpc_nearest near;
  fmpc_real best = 1e30f;
  int32_t r, best_r = -1;
  int i, worst, qp;
  near.n = 0;

  if (hint >= 0 && hint < FMPC_REGIONS) {
    r = hint;
  } else {
    /* The region beside x, else the seed grid's: the region at the centre
       of x's cell of X. */
    r = fmpc_near_seed(x);
    if (r < 0) r = fmpc_grid[fmpc_cell_of(x, 0)];
  }
  r = fmpc_walk(r, x, d, &near, sp);
  if (r >= 0) return r;
  /* The walk failed. Beyond a supporting half-space of the feasible set
     (by more than the margin), x is outside: no QP needed. */
  for (i = 0; i < FMPC_KROWS; ++i) {
    if (fmpc_dot6(&fmpc_KH[i * 6], x) - fmpc_Kh[i] > FMPC_OUTSIDE_MARGIN) return -1;
  }
  /* Else a region the walk tried may hold x within the library's
     tolerance (a facet point of a thin region, which the walk's exact
     test calls outside by round-off): as the loose answer below, before
     the QP and its subset search pay for dozens of KKT solves. Only the
     regions within FMPC_LOOSE_RAW in the walk's units are scaled here (a
     KKT solve and six more each); the answer below scales every one. */
  r = fmpc_loose(&near, FMPC_LOOSE_RAW, x, d, sp, &best);
  if (r >= 0 && best <= FMPC_LOOSE_TOL) return r;
  /* Else the QP names the optimal active set; it or a set one move away is
     the region. */
  qp = fmpc_qp_beside(&near, x, d, &s);
  if (qp != 1 && s.k <= FMPC_NZ) {
    /* Infeasible, perhaps by round-off beyond a boundary facet: the set the
       solve ended on, or that set with one more row, may still be the
       region that holds x loosely. */
    const fmpc_kkt last = s;
    int add;
    for (add = -1; add < FMPC_M; ++add) {
      const int32_t cand = fmpc_moved(&last, -1, add);
      if (cand >= 0) fmpc_offer(&near, cand, fmpc_violation(cand, x, d, &s, &worst, 0));
    }
  } else {
    const int32_t found = fmpc_degenerate_sets(&s, x, d, &near, sp);
    if (found >= 0) return found;
    opt = s;
  }
  /* No region holds x exactly: as the library, the least violated region
     within FMPC_LOOSE_TOL (in the library's units; lowest id on ties)
     answers, of those tried that came nearest. */
  best_r = fmpc_loose(&near, 1e30f, x, d, sp, &best);
  if (best_r >= 0 && best <= FMPC_LOOSE_TOL) return best_r;
  /* Last, along the segment from the cell's centre. */
  r = fmpc_line_walk(x, d, sp);
  if (r >= 0) return r;
  /* The QP proved x feasible and found its optimum, but no region tried
     holds x: the search's limits (FMPC_MAX_FLIPS, FMPC_MAX_TIGHT) left out
     the set the builder kept. The optimum is the law's value at x (the QP
     is strictly convex, so every region holding x gives it), so x is
     answered from it, not called outside, and named by the least violated
     region tried; where the precision's optimum is not accurate enough
     (FMPC_QP_ANSWERS 0: float), x is called outside. */
  if (FMPC_QP_ANSWERS && qp == 1 && best_r >= 0) {
    /* Its multipliers refined as a region's (the solve's own are off by
       its steps' round-off, in float by up to 5e-2 in v). */
    fmpc_kkt_refine(&opt, d, FMPC_REFINE);
    *sp = opt;
    return best_r;
  }
  return -1;
}

int fmpc_evaluate(const fmpc_real x[6], fmpc_real psi, int32_t hint, fmpc_output* out) {
  fmpc_rhs d;
  fmpc_real xq[6];
  fmpc_kkt s;
  int32_t r;
  int i, clipped = 0, worst;
  for (i = 0; i < 6; ++i) {
    if (!(x[i] - x[i] == 0)) return FMPC_INVALID; /* NaN or infinite */
  }
  if (!(psi - psi == 0)) return FMPC_INVALID;
  /* X is a box. A state beyond it by at most FMPC_LOOSE_TOL is located at
     its nearest point of X (as the library's least violated region holds
     that point), and the law is evaluated at the state itself. */
  for (i = 0; i < 6; ++i) {
    xq[i] = x[i];
    if (x[i] < fmpc_xlo[i] - FMPC_LOOSE_TOL || x[i] > fmpc_xhi[i] + FMPC_LOOSE_TOL)
      return FMPC_OUTSIDE;
    if (x[i] < fmpc_xlo[i]) xq[i] = fmpc_xlo[i];
    if (x[i] > fmpc_xhi[i]) xq[i] = fmpc_xhi[i];
    clipped |= xq[i] != x[i];
  }
  fmpc_rhs_at(&d, xq);
  r = fmpc_locate(xq, &d, hint, &s);
  if (r < 0) return FMPC_OUTSIDE;
  if (clipped) {
    fmpc_rhs_at(&d, x);
    (void)fmpc_violation(r, x, &d, &s, &worst, 0);
    if (!(fmpc_scaled_violation(r, x, &d, &s) <= FMPC_LOOSE_TOL)) return FMPC_OUTSIDE;
  }
  fmpc_answer(r, x, psi, &s, out);
  return FMPC_OK;
}
)C";
