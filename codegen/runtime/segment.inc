// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// Where walks start (x's seed-grid cell, the region whose centre lies beside
// x) and the walk along a segment from the cell's centre to x.
static const char* const kCRuntimeSegment = R"C(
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
static int32_t fmpc_seed_beside(const fmpc_real* x) {
  uint16_t q[6];
  uint32_t cell = 0, node = 1, r;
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
    const unsigned axis = (fmpc_near_dim[node >> 1] >> ((node & 1u) * 4u)) & 15u;
    node = 2u * node + (q[axis] >= fmpc_near_cut[node] ? 1u : 0u);
  }
  r = fmpc_near_leaf[node - (1u << FMPC_NEAR_DEPTH)];
  if (r == 0xFFFFu) return -1;
  /* The leaf's region's centre to 4 bits, compared at its bin's middle. */
  for (i = 0; i < 6; ++i) {
    const uint32_t c =
        (fmpc_near_point[3u * r + (uint32_t)i / 2u] >> (((uint32_t)i & 1u) * 4u)) & 15u;
    const int32_t e = (int32_t)(q[i] >> 8) - (int32_t)((c << 4) | 8u);
    dist2 += e * e;
  }
  return dist2 <= FMPC_NEAR_DIST * FMPC_NEAR_DIST ? (int32_t)r : -1;
}

/* The step above, marked (FMPC_MARK) for its time on the board. */
static int32_t fmpc_near_seed(const fmpc_real* x) {
  int32_t r;
  FMPC_MARK(FMPC_STEP_NEAR_SEED, 1);
  r = fmpc_seed_beside(x);
  FMPC_MARK(FMPC_STEP_NEAR_SEED, 0);
  return r;
}

/* Region r along the segment g + t (x - g), t in [0, 1]: its worst facet
   at x (at_x) and at t = ts (at_s), and where (exit, least t over the
   facets rising along the segment; 1e30 when none) and by which facet row
   (row, -1: none) the segment leaves it. Along a segment a region's facet
   values are affine (its multipliers and slacks are affine in x), so its
   values at g and at x (one factorisation, two solves, from the right-hand
   sides there, dg and dx) give them all. Leaves r's active set and its
   multipliers at x, unrefined, in s. */
typedef struct {
  fmpc_real at_x, at_s, exit;
  int row;
} fmpc_pass;

static fmpc_pass fmpc_pass_of(int32_t r, fmpc_rhs* dg, fmpc_rhs* dx, fmpc_kkt* s, fmpc_real ts) {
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
  for (f = 0, pos = 0; f < nf; ++f) at_g[f] = fmpc_facet_value(s, facet[f], dg, &pos);
  for (i = 0; i < s->k; ++i) s->lam[i] = -fmpc_d(dx, s->rows[i]);
  fmpc_chol_solve(s, s->lam);
  for (f = 0, pos = 0; f < nf; ++f) {
    const fmpc_real v = fmpc_facet_value(s, facet[f], dx, &pos);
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

/* The step above, marked (FMPC_MARK) for its time on the board. */
static fmpc_pass fmpc_segment_pass(int32_t r, fmpc_rhs* dg, fmpc_rhs* dx, fmpc_kkt* s,
                                   fmpc_real ts) {
  fmpc_pass p;
  FMPC_MARK(FMPC_STEP_SEGMENT_PASS, 1);
  p = fmpc_pass_of(r, dg, dx, s, ts);
  FMPC_MARK(FMPC_STEP_SEGMENT_PASS, 0);
  return p;
}

/* Where the region fmpc_across names beyond a crossing does not go on
   along the segment (a facet with several regions beyond it, or a
   crossing where more rows than the crossed one meet): the sets that
   differ from r's (in s) in rows tight at the crossing q, inactive rows
   with no slack there and active ones with no multiplier (within
   FMPC_SEG_TIGHT_TOL), every nonempty subset of at most FMPC_SEG_TIGHT of
   them toggled. The first that holds the exit point and goes on past t,
   with its pass in *out and its KKT state in *beyond; -1 when none, when
   the walk's *passes of such sets reach FMPC_MAX_SEG_PASSES, or when *left
   cannot pay (for the solve at q and the scan of the rows, a find for each
   set built, a pass). */
static int32_t fmpc_cross_degenerate(const fmpc_kkt* s, const fmpc_real* q, fmpc_rhs* dg,
                                     fmpc_rhs* dx, fmpc_real t, fmpc_real ts, int32_t named,
                                     fmpc_kkt* beyond, fmpc_pass* out, int* passes,
                                     int32_t* left) {
  fmpc_rhs dq;
  fmpc_kkt at = *s; /* r's set, factored by its pass: only the solve at q */
  uint8_t tight[FMPC_SEG_TIGHT], in[FMPC_M], rows[FMPC_M];
  int nt = 0, j, pos = 0, mask, b, k;
  if (!fmpc_spend(left, FMPC_COST_TEST + FMPC_M * FMPC_COST_HALF_SPACE)) return -1;
  fmpc_rhs_at(&dq, q);
  for (j = 0; j < at.k; ++j) at.lam[j] = -fmpc_d(&dq, at.rows[j]);
  fmpc_chol_solve(&at, at.lam);
  for (j = 0; j < FMPC_M; ++j) in[j] = 0;
  for (j = 0; j < at.k; ++j) in[at.rows[j]] = 1;
  for (j = 0; j < FMPC_M; ++j) {
    const fmpc_real v = fmpc_facet_value(&at, j, &dq, &pos);
    if (v >= -FMPC_SEG_TIGHT_TOL && v <= FMPC_SEG_TIGHT_TOL) {
      if (nt == FMPC_SEG_TIGHT) return -1; /* too degenerate: the QP decides */
      tight[nt++] = (uint8_t)j;
    }
  }
  for (mask = 1; mask < (1 << nt); ++mask) {
    int32_t c;
    /* Each set is paid for (a find's worth) before it is built from the
       rows, stored or too large. */
    if (!fmpc_spend(left, FMPC_COST_FIND)) return -1;
    for (b = 0; b < nt; ++b) in[tight[b]] ^= (uint8_t)((mask >> b) & 1);
    for (j = 0, k = 0; j < FMPC_M; ++j) {
      if (in[j]) rows[k++] = (uint8_t)j;
    }
    for (b = 0; b < nt; ++b) in[tight[b]] ^= (uint8_t)((mask >> b) & 1);
    if (k > FMPC_NZ) continue;
    c = fmpc_find(rows, k);
    if (c < 0 || c == named) continue;
    if (*passes == FMPC_MAX_SEG_PASSES || !fmpc_spend(left, FMPC_COST_SEGMENT_PASS)) return -1;
    ++*passes;
    *out = fmpc_segment_pass(c, dg, dx, beyond, ts);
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
   a convex region meets a segment once. At most FMPC_MAX_LINE crossings,
   each step's move and pass paid from *left, and the exact test where the
   segment ends in the region; -1 when it gives up. Before the QP it found
   the region at 64 % of the states the facet walk failed at, but a walk of 10 to 30 crossings costs
   about what the QP does, and the rest paid both (docs/embedded.md). */
static int32_t fmpc_line_walk(const fmpc_real* x, fmpc_rhs* d, fmpc_kkt* sp, int32_t* left) {
  fmpc_real g[6], len2 = 0, push, t = 0;
  fmpc_rhs dg;
  fmpc_kkt s, beyond;
  fmpc_pass p;
  int32_t r = fmpc_grid[fmpc_cell_of(x, g)];
  int i, step, worst, degenerate = 0, passes = 0;
  for (i = 0; i < 6; ++i) len2 += (x[i] - g[i]) * (x[i] - g[i]);
  push = len2 > 0 ? FMPC_SEG_PUSH / FMPC_SQRT(len2) : 1;
  fmpc_rhs_at(&dg, g);
  if (!fmpc_spend(left, FMPC_COST_SEGMENT_PASS)) return -1;
  p = fmpc_segment_pass(r, &dg, d, &s, 0);
  if (p.at_s > FMPC_SEG_TOL) return -1; /* the seed does not hold the centre */
  for (step = 0;; ++step) {
    fmpc_pass q;
    int32_t next;
    fmpc_real ts;
    /* The answer is decided as the facet walk's is (refined, exact), and
       paid for only where it is tried: where the segment ends in r (until
       session 29 every crossing paid a test it did not take, 14 of them at
       the hardest facet point). */
    if (p.at_x <= FMPC_SEG_TOL) {
      if (!fmpc_spend(left, fmpc_cost_test(r))) return -1;
      if (fmpc_violation(r, x, d, sp, &worst, 1) <= FMPC_HOLD_TOL) return r;
    }
    if (p.row < 0 || p.row >= FMPC_M || step == FMPC_MAX_LINE) return -1;
    if (p.exit > t) t = p.exit;
    ts = t + push < 1 ? t + push : 1;
    if (!fmpc_spend(left, FMPC_COST_MOVE + FMPC_COST_SEGMENT_PASS)) return -1;
    next = fmpc_across(r, &s, p.row);
    if (next >= 0) q = fmpc_segment_pass(next, &dg, d, &beyond, ts);
    if (next < 0 || q.at_s > FMPC_SEG_TOL || !(q.exit > t)) {
      fmpc_real at[6];
      if (degenerate == FMPC_MAX_SEG_DEGENERATE) return -1;
      ++degenerate;
      for (i = 0; i < 6; ++i) at[i] = g[i] + t * (x[i] - g[i]);
      next =
          fmpc_cross_degenerate(&s, at, &dg, d, t, ts, next, &beyond, &q, &passes, left);
      if (next < 0) return -1;
    }
    r = next;
    p = q;
    s = beyond;
  }
}
)C";
