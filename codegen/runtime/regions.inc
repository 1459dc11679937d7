// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// A region as the runtime knows it: its record (active and facet masks), the
// look-up of an active set by its mask (binary search over the mask order),
// its facets' values at the KKT point, its violation at x (in the walk's
// units and scaled as the library's), and the move rule's region across a
// facet.
static const char* const kCRuntimeRegions = R"C(
/* Region r's record: a mask of its active rows (FMPC_ABYTES bytes; row j
   is bit j % 8 of byte j / 8), then a mask of its facet rows among the
   constraint rows (FMPC_FBYTES bytes; X's rows are left out, as no state
   clipped into X violates them). Fixed size: found by an index. */
static const uint8_t* fmpc_record(int32_t r) { return &fmpc_regions[r * FMPC_REC]; }

/* The rows set in an active mask (FMPC_ABYTES bytes). */
static int fmpc_mask_rows(const uint8_t* mask) {
  int l, k = 0;
  for (l = 0; l < FMPC_ABYTES; ++l) {
    unsigned b = mask[l];
    for (; b; b &= b - 1u) ++k;
  }
  return k;
}

/* The number of region r's active rows. */
static int fmpc_active_rows(int32_t r) { return fmpc_mask_rows(fmpc_record(r)); }

static int fmpc_stored(int32_t r);

/* Region r's slot among the stored regions (float cannot factor it: its
   rows decide, no KKT solve), given its active rows, or -1. A compare
   first: no stored region has fewer than FMPC_STORED_K active rows. */
static int fmpc_stored_slot(int32_t r, int rows) {
#if FMPC_STORED
  return rows >= FMPC_STORED_K ? fmpc_stored(r) : -1;
#else
  (void)r, (void)rows;
  return -1;
#endif
}

/* What a test of region r costs in a query's allowance: the most a test of
   a region with as many active rows took on the board, with margin
   (codegen/worst_case.hpp's test_cost), and a stored region's by its rows. */
static int32_t fmpc_cost_test(int32_t r) {
  const int rows = r == FMPC_HUB ? 0 : fmpc_active_rows(r);
  return fmpc_stored_slot(r, rows) >= 0 ? FMPC_COST_STORED_TEST : fmpc_cost_test_rows[rows];
}

/* What a steering test of region r costs before it refines (the rest of
   fmpc_cost_test is paid where it refines: fmpc_test_region). */
static int32_t fmpc_cost_steer(int32_t r) {
  const int rows = r == FMPC_HUB ? 0 : fmpc_active_rows(r);
  return fmpc_stored_slot(r, rows) >= 0 ? FMPC_COST_STORED_TEST : fmpc_cost_steer_rows[rows];
}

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
  int32_t r;
  FMPC_MARK(FMPC_STEP_FIND, 1);
  for (i = 0; i < FMPC_ABYTES; ++i) q[i] = 0;
  for (i = 0; i < k; ++i) q[rows[i] / 8] |= (uint8_t)(1u << (rows[i] % 8));
  r = fmpc_find_mask(q);
  FMPC_MARK(FMPC_STEP_FIND, 0);
  return r;
}

#if FMPC_FLOAT
/* How far from 0 the Gram table's slack of row j, fmpc_row_times_u - d_j,
   may lie by float's rounding: (k + 2) roundings of each term of
   sum_i |lam_i| |M_i| |M_j| (|W_ji| <= |M_i| |M_j|) and of d_j's terms,
   at most fmpc_dscale[j] = |w_j| + |D_j| |x| over X, doubled twice. lam1
   is sum_i |lam_i| |M_i| (fmpc_lam1). */
#define FMPC_SLACK_ROUND (4.0f * (FMPC_NZ + 2) * 5.96046448e-8f)

static fmpc_real fmpc_lam1(const fmpc_kkt* s) {
  fmpc_real a = 0;
  int i;
  for (i = 0; i < s->k; ++i) a += (s->lam[i] < 0 ? -s->lam[i] : s->lam[i]) * fmpc_Mnorm[s->rows[i]];
  return a;
}

/* Inactive row j's slack side M_j u - d_j at the KKT point in s, given as
   g from the Gram table: where g lies within its rounding of 0, where
   holding x is decided, again from the plan u itself and d_j exact
   (fmpc_residual, as the refinement that made u consistent with the
   active rows reads them; session 35: the Gram table's slack, with float's
   own d_j, changed the status of 2 to 5 of scripts/embedded.sh's facet
   points and answered one 1.2e-3 off in v). u is formed once a test, in
   *u. */
static fmpc_real fmpc_slack(const fmpc_kkt* s, int j, fmpc_real g, fmpc_rhs* d, fmpc_real lam1,
                            fmpc_real* u, int* have_u) {
  if (!(g > -FMPC_SLACK_ROUND * (lam1 * fmpc_Mnorm[j] + fmpc_dscale[j]))) return g;
  if (!*have_u) {
    fmpc_plan(s, u);
    *have_u = 1;
  }
  return fmpc_residual(j, u, d);
}
#endif

/* The largest violation of the facets (nf rows, ascending) at the KKT
   point in s, and the facet attaining it. A facet's violation is a scaled
   distance: the multiplier of an active row, or the slack of another.
   exact: s's multipliers are refined, and in float the slacks near 0 are
   computed again from the plan and d exact (fmpc_slack); a walk's
   steering reads them from the Gram table alone. The facets violated are
   kept in s->over and s->nover. */
static fmpc_real fmpc_facet_top(fmpc_kkt* s, const uint8_t* facet, int nf, fmpc_rhs* d,
                                int exact, int* worst) {
  fmpc_real top = -1e30f;
  int f, pos = 0;
  for (f = 0; f < FMPC_ABYTES; ++f) s->over[f] = 0;
  s->nover = 0;
#if FMPC_FLOAT
  fmpc_real u[FMPC_NZ];
  int have_u = 0;
  const fmpc_real lam1 = exact ? fmpc_lam1(s) : 0;
#else
  (void)exact;
#endif
  *worst = -1;
  for (f = 0; f < nf; ++f) {
    const int j = facet[f];
    fmpc_real v;
    /* Facets and active rows are both ascending: merge (pos walks
       s->rows). Written out, not called: the walk's hot loop (a call cost
       a region test a tenth more). */
    while (pos < s->k && s->rows[pos] < j) ++pos;
    if (pos < s->k && s->rows[pos] == j) {
      v = -s->lam[pos] * fmpc_Mnorm[j];
    } else {
      v = fmpc_row_times_u(s, j) - fmpc_d(d, j);
#if FMPC_FLOAT
      if (exact) v = fmpc_slack(s, j, v, d, lam1, u, &have_u);
#endif
      v /= fmpc_Mnorm[j];
    }
    if (v > 0) {
      s->over[j / 8] |= (uint8_t)(1u << (j % 8));
      ++s->nover;
    }
    if (v > top) {
      top = v;
      *worst = j;
    }
  }
  return top;
}

/* The slot of region r among the stored regions (those float cannot
   factor: their rows and first move's law are stored, centred at their
   centres), or -1. A binary search of a few ids, after one compare with
   their range (a region test asks first whether r has FMPC_STORED_K
   active rows, the fewest a stored region has: the hot path pays a
   compare, not a search). */
static int fmpc_stored(int32_t r) {
#if FMPC_STORED
  int lo = 0, hi = FMPC_STORED - 1;
  if (r < fmpc_st_id[0] || r > fmpc_st_id[FMPC_STORED - 1]) return -1;
  while (lo <= hi) {
    const int mid = lo + (hi - lo) / 2;
    if (fmpc_st_id[mid] == r) return mid;
    if (fmpc_st_id[mid] < r) lo = mid + 1; else hi = mid - 1;
  }
#else
  (void)r;
#endif
  return -1;
}

#if FMPC_STORED
/* x - c as two floats, s + t exactly (Knuth's two-sum of x and -c). */
static void fmpc_two_diff6(const fmpc_real* x, const fmpc_real* c, fmpc_real* s, fmpc_real* t) {
  int i;
  for (i = 0; i < 6; ++i) {
    const fmpc_real d = x[i] - c[i], z = d - x[i];
    s[i] = d;
    t[i] = (x[i] - (d - z)) + (-c[i] - z);
  }
}

/* The largest of stored region slot's facet values at x, b + a (x - c)
   (unit rows: the library's units), and the facet row attaining it. */
static fmpc_real fmpc_stored_top(int slot, const fmpc_real* x, int* worst) {
  fmpc_real s[6], t[6], top = -1e30f;
  int f;
  fmpc_two_diff6(x, &fmpc_st_c[slot * 6], s, t);
  for (f = fmpc_st_first[slot]; f < fmpc_st_first[slot + 1]; ++f) {
    const fmpc_real v = fmpc_dot6_twofold(fmpc_st_b[f], fmpc_st_bl[f], &fmpc_st_a[f * 6],
                                          &fmpc_st_al[f * 6], s, t);
    if (v > top) {
      top = v;
      *worst = fmpc_st_row[f];
    }
  }
  return top;
}
#endif

/* The largest violation of region r's facets at x (scaled distances) and
   the facet attaining it; a large value when its active set fails. With
   steer, a region violated by more than FMPC_STEER_TOL before refinement is
   left at that (a walk step only needs the facet to cross: refinement
   moves a violation by far less), and the KKT point in s is unrefined;
   else *refine is set, and fmpc_test_refine finishes the test (paid for
   apart: fmpc_violation) from r's facet rows, which this test leaves in
   facet[0 .. *nf) (session 36: it listed them again). */
static fmpc_real fmpc_test_region(int32_t r, const fmpc_real* x, fmpc_rhs* d, fmpc_kkt* s,
                                  int* worst, int steer, int* refine, uint8_t* facet, int* nf) {
  const uint8_t* rec = fmpc_record(r);
  fmpc_real top;
  *worst = -1;
  s->partial = 0;
  s->nover = 0;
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
  s->k = fmpc_rows_of(rec, FMPC_ABYTES, s->rows);
#if FMPC_STORED
  {
    /* Float cannot factor its active set: its stored rows decide, and s
       holds its rows only (no factor, no multipliers: fmpc_answer and
       fmpc_scaled_violation read the stored region, the QP starts cold). */
    const int slot = fmpc_stored_slot(r, s->k);
    if (slot >= 0) {
      FMPC_MARK(FMPC_STEP_STORED_TEST, 1);
      top = fmpc_stored_top(slot, x, worst);
      FMPC_MARK(FMPC_STEP_STORED_TEST, 0);
      return top;
    }
  }
#endif
  *nf = fmpc_rows_of(rec + FMPC_ABYTES, FMPC_FBYTES, facet);
  if (!fmpc_kkt_solve(s, d, steer ? 0 : FMPC_REFINE)) return 1e30f;
  top = fmpc_facet_top(s, facet, *nf, d, !steer, worst);
  if (!steer || top > FMPC_STEER_TOL) {
    s->partial = steer;
    return top;
  }
  *refine = 1;
  return top;
}

/* The rest of a steering test of region r whose unrefined reading top
   lay within FMPC_STEER_TOL of 0: refined, and its facets (nf rows in
   facet, as the steering part listed them) read again unless it lies
   inside by more than refinement can move (then refined only for the
   answer). */
static fmpc_real fmpc_test_refine(fmpc_rhs* d, fmpc_kkt* s, fmpc_real top, const uint8_t* facet,
                                  int nf, int* worst) {
  fmpc_kkt_refine(s, d, FMPC_REFINE);
  if (top < -FMPC_STEER_TOL) return top;
  return fmpc_facet_top(s, facet, nf, d, 1, worst);
}

/* The test above, marked (FMPC_MARK) for its time on the board: as a
   test, as a test of a region with its number of active rows, and with
   steer its part up to the decision to refine. A steering test's caller
   pays fmpc_cost_steer(r); where it goes on to refine, it pays the rest
   of fmpc_cost_test(r) from *left (session 35: a walk step that leaves
   its region paid for a refinement it did not run), and where *left
   cannot pay, it has spent the allowance and holds nothing. */
static fmpc_real fmpc_violation(int32_t r, const fmpc_real* x, fmpc_rhs* d, fmpc_kkt* s,
                                int* worst, int steer, int32_t* left) {
  fmpc_real v;
  uint8_t facet[8 * FMPC_FBYTES];
  int refine = 0, nf = 0;
#if FMPC_MARKED
  const int rows = fmpc_active_rows(r);
  FMPC_MARK(FMPC_STEP_TEST_ROWS + rows, 1);
  if (steer) FMPC_MARK(FMPC_STEP_STEER_ROWS + rows, 1);
#endif
  FMPC_MARK(FMPC_STEP_TEST, 1);
  v = fmpc_test_region(r, x, d, s, worst, steer, &refine, facet, &nf);
#if FMPC_MARKED
  if (steer) FMPC_MARK(FMPC_STEP_STEER_ROWS + rows, 0);
#endif
  if (refine) {
    const int32_t rest = fmpc_cost_test_rows[s->k] - fmpc_cost_steer_rows[s->k];
    v = rest <= 0 || fmpc_spend(left, rest) ? fmpc_test_refine(d, s, v, facet, nf, worst)
                                             : 1e30f;
  }
  FMPC_MARK(FMPC_STEP_TEST, 0);
#if FMPC_MARKED
  FMPC_MARK(FMPC_STEP_TEST_ROWS + rows, 0);
#endif
  return v;
}

#if FMPC_FLOAT
/* The largest row sum of the first move's gains dv/dx = Zx + Zu M_A' P at
   the KKT point in s, P = (M_A M_A')^-1 D_A (fmpc_scaled_violation's):
   (Zu M_A' P)_ic = sum_l (Zu_i . M_l) P_lc, Zu M' tabled (fmpc_ZuM). */
static fmpc_real fmpc_law_gain(const fmpc_kkt* s, const fmpc_real* P) {
  fmpc_real most = 0;
  int i, c, l;
  for (i = 0; i < 3; ++i) {
    fmpc_real row = 0;
    for (c = 0; c < 6; ++c) {
      fmpc_real g = fmpc_Zx[i * 6 + c];
      for (l = 0; l < s->k; ++l) g += fmpc_ZuM[i * FMPC_M + s->rows[l]] * P[l * 6 + c];
      row += g < 0 ? -g : g;
    }
    if (row > most) most = row;
  }
  return most;
}
#endif

/* max over region r's facets of its half-space row as the library stores
   it (unit normal in x): the distance-like violation the loose answer is
   chosen by. In float, with gain, also the largest row sum of the first
   move's gains dv/dx = Zx + Zu M_A' P in *gain (0 for a stored region,
   which answers no state loosely). Precondition: s holds r's KKT point
   (fmpc_violation). */
static fmpc_real fmpc_scaled_violation(int32_t r, const fmpc_real* x, fmpc_rhs* d,
                                       const fmpc_kkt* s, fmpc_real* gain) {
  fmpc_real P[FMPC_NZ * 6], col[FMPC_NZ];
  uint8_t facet[8 * FMPC_FBYTES];
  const int nf = fmpc_rows_of(fmpc_record(r) + FMPC_ABYTES, FMPC_FBYTES, facet);
  fmpc_real top = -1e30f;
  int f, i, c;
#if FMPC_FLOAT
  fmpc_real u[FMPC_NZ];
  int have_u = 0;
  fmpc_real lam1;
#endif
  (void)x; /* read by the stored regions' rows only (float) */
  if (gain) *gain = 0;
  FMPC_MARK(FMPC_STEP_SCALED, 1);
#if FMPC_STORED
  {
    /* A stored region's rows are the library's already. */
    const int slot = fmpc_stored(r);
    if (slot >= 0) {
      top = fmpc_stored_top(slot, x, &f);
      FMPC_MARK(FMPC_STEP_SCALED, 0);
      return top;
    }
  }
#endif
#if FMPC_FLOAT
  lam1 = fmpc_lam1(s);
#endif
  /* P = (M_A M_A')^-1 D_A: lambda(x) = -P x - const, so row i of P is the
     gradient of -lambda_i. */
  for (c = 0; c < 6; ++c) {
    for (i = 0; i < s->k; ++i) col[i] = fmpc_D[s->rows[i] * 6 + c];
    fmpc_chol_solve(s, col);
    for (i = 0; i < s->k; ++i) P[i * 6 + c] = col[i];
  }
#if FMPC_FLOAT
  if (gain) *gain = fmpc_law_gain(s, P);
#endif
  for (f = 0; f < nf; ++f) {
    const int j = facet[f];
    fmpc_real v, grad[6], n2 = 0;
    int pos = -1;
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
      fmpc_real wa[FMPC_NZ]; /* M_j M_A', read once */
      v = fmpc_row_times_u(s, j) - fmpc_d(d, j);
#if FMPC_FLOAT
      v = fmpc_slack(s, j, v, d, lam1, u, &have_u);
#endif
      for (i = 0; i < s->k; ++i) wa[i] = w[s->rows[i]];
      for (c = 0; c < 6; ++c) {
        grad[c] = -fmpc_D[j * 6 + c];
        FMPC_UNROLL
        for (i = 0; i < s->k; ++i) grad[c] += wa[i] * P[i * 6 + c];
      }
    }
    for (c = 0; c < 6; ++c) n2 += grad[c] * grad[c];
    if (!(n2 > 0)) continue; /* a row constant in x is no facet */
    v /= FMPC_SQRT(n2);
    if (v > top) top = v;
  }
  FMPC_MARK(FMPC_STEP_SCALED, 0);
  return top;
}

/* 1 when row j is in the set in s. */
static int fmpc_in_set(const fmpc_kkt* s, int j) {
  int i;
  for (i = 0; i < s->k; ++i) {
    if (s->rows[i] == j) return 1;
  }
  return 0;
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
static int32_t fmpc_region_across(int32_t region, const fmpc_kkt* s, int j) {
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

/* The step above, marked (FMPC_MARK) for its time on the board. */
static int32_t fmpc_across(int32_t region, const fmpc_kkt* s, int j) {
  int32_t r;
  FMPC_MARK(FMPC_STEP_MOVE, 1);
  r = fmpc_region_across(region, s, j);
  FMPC_MARK(FMPC_STEP_MOVE, 0);
  return r;
}

/* The region whose active set is region r's with every facet its test
   found violated at x flipped at once (each dropped if active, else
   added), where there are two or more, marked as a find; -1 where that set
   is no region, or is prev, the region the walk came from. Near the
   corners of X, where regions crowd about a lower-dimensional face, the
   walk crossed them one facet a step (session 36: this move took the
   queries of scripts/embedded.sh counted over 50,000 from 2,567 to
   1,968 on the host). */
static int32_t fmpc_flipped(int32_t r, const fmpc_kkt* s, int32_t prev) {
  const uint8_t* rec = fmpc_record(r);
  uint8_t q[FMPC_ABYTES];
  int32_t found = -1;
  int l;
  FMPC_MARK(FMPC_STEP_FIND, 1);
  for (l = 0; l < FMPC_ABYTES; ++l) q[l] = (uint8_t)(rec[l] ^ s->over[l]);
  if (fmpc_mask_rows(q) <= FMPC_NZ) found = fmpc_find_mask(q);
  FMPC_MARK(FMPC_STEP_FIND, 0);
  return found == prev ? -1 : found;
}
)C";
