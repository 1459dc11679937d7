// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// Point location in order (the walk, K's half-spaces of feasible.inc, the
// loose answer, the QP and its subset search, the QP relaxed by K's margin)
// and fmpc_evaluate, the interface.
static const char* const kCRuntimeLocate = R"C(
/* fmpc_qp started from the least violated region the walk tried, its
   multipliers solved at x (the dual method from a set near the optimum
   takes a few steps, not the seven to thirty a cold start takes at the
   states where the walk fails); cold where there is none, its set is
   dependent or stored, or *left cannot pay for its test. */
static int fmpc_qp_beside(const fmpc_nearest* near, const fmpc_real* x, fmpc_rhs* d,
                          fmpc_kkt* s, int32_t* left) {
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
  /* A stored region (float cannot factor its set) gives no multipliers. */
  if (from < 0 || fmpc_stored(from) >= 0 || !fmpc_spend(left, fmpc_cost_steer(from)) ||
      fmpc_violation(from, x, d, s, &worst, 1, left) > 1e29f)
    return fmpc_qp(d, s, 0, left);
  return fmpc_qp(d, s, 1, left);
}

/* Of the regions tried that came nearest, those within raw_limit in the
   walk's units: the least violated in the library's units (lowest id on
   ties), that violation in *best, and, when it is within tol (an answer,
   fmpc_outside_k's), its KKT point in *sp; -1 when none, or when *left cannot
   pay for a scaled test. Each region's KKT point is the one its test left
   in near, refined first where that test did not (a walk step's; the
   refined point is kept), as a test of it again would give it to the bit. */
static int32_t fmpc_loose(fmpc_nearest* near, fmpc_real raw_limit, fmpc_real tol,
                          const fmpc_real* x, fmpc_rhs* d, fmpc_kkt* sp, fmpc_real* best,
                          int32_t* left) {
  int32_t best_r = -1;
  int i, at = -1;
  *best = 1e30f;
  for (i = 0; i < near->n; ++i) {
    fmpc_real v;
    /* A stored region's test (its raw violation) has no float rounding to
       forgive, and its gains of 1e5 would turn FMPC_LOOSE_TOL into 1e-2 in
       v: it answers only where it holds x. */
    if (near->raw[i] > raw_limit ||
        (near->raw[i] > FMPC_HOLD_TOL && fmpc_stored(near->region[i]) >= 0))
      continue;
    if (near->raw[i] > 1e29f) continue; /* its set is dependent */
    if (!fmpc_kept_scaled(near, i, x, d, left, &v)) break;
    if (v < *best || (v == *best && near->region[i] < best_r)) {
      *best = v;
      best_r = near->region[i];
      at = i;
    }
  }
  /* Out of its allowance before every region was scaled: no answer (the
     least violated of some is not the loose answer). */
  if (*left < 0) {
    *best = 1e30f;
    return -1;
  }
  if (best_r >= 0 && *best <= tol) *sp = near->kkt[at];
  return best_r;
}

#if FMPC_STORED
/* 1 when box (its lower corner, then its upper) holds x. */
static int fmpc_in_box(const fmpc_real* box, const fmpc_real* x) {
  int i;
  for (i = 0; i < 6; ++i) {
    if (!(x[i] >= box[i] && x[i] <= box[6 + i])) return 0;
  }
  return 1;
}
#endif

/* The stored region holding x (its test exact), or -1. The regions float
   cannot factor are slivers: the walk's float tests of the regions beside
   them hardly lead into them, and the QP, whose factorization fails there
   too, never names them; and a region beside one can hold x by float's
   test where the sliver holds it exactly, its law up to 1e5 times the
   distance off. So each whose box holds x is tested, once a query: after a
   failed walk, or else after any other region is found (fmpc_locate): the
   boxes paid a find's worth each FMPC_STORED_PER_FIND, each tested a
   test's. */
static int32_t fmpc_stored_holding(const fmpc_real* x, fmpc_rhs* d, fmpc_kkt* sp,
                                   int32_t* left) {
#if FMPC_STORED
  int slot, worst;
  for (slot = 0; slot < FMPC_STORED; ++slot) {
    if (slot % FMPC_STORED_PER_FIND == 0 && !fmpc_spend(left, FMPC_COST_FIND)) return -1;
    if (!fmpc_in_box(&fmpc_st_box[slot * 12], x)) continue;
    if (!fmpc_spend(left, fmpc_cost_test(fmpc_st_id[slot]))) return -1;
    if (fmpc_violation(fmpc_st_id[slot], x, d, sp, &worst, 0, left) <= FMPC_HOLD_TOL)
      return fmpc_st_id[slot];
  }
#else
  (void)x, (void)d, (void)sp, (void)left;
#endif
  return -1;
}

/* After an infeasible solve (perhaps by round-off beyond a boundary
   facet), the set it ended on, *last, or that set with one more row, may
   still be the region that holds x, exactly or loosely: each is tested (a
   find and a test paid from *left) and offered to near. A row already in
   the set would name the set itself again: it is skipped, unpaid (session
   31: the hardest facet points paid up to 12 tests of one region). The
   first that holds x exactly answers, its KKT point in *sp (session 33:
   the rest were tested, and the loose answer then scaled four, for the
   region already found); else -1. */
static int32_t fmpc_offer_ended_on(const fmpc_kkt* last, const fmpc_real* x, fmpc_rhs* d,
                                   fmpc_nearest* near, fmpc_kkt* sp, int32_t* left) {
  fmpc_kkt s;
  int add, worst;
  for (add = -1; add < FMPC_M; ++add) {
    int32_t cand;
    fmpc_real v;
    if (add >= 0 && fmpc_in_set(last, add)) continue;
    if (!fmpc_spend(left, FMPC_COST_FIND)) break;
    cand = fmpc_moved(last, -1, add);
    if (cand < 0) continue;
    if (!fmpc_spend(left, fmpc_cost_test(cand))) break;
    v = fmpc_violation(cand, x, d, &s, &worst, 0, left);
    if (v <= FMPC_HOLD_TOL) { /* exactly: no loose answer needed */
      *sp = s;
      return cand;
    }
    fmpc_offer(near, cand, v, &s);
  }
  return -1;
}

/* After an infeasible solve where K's half-spaces put x within
   FMPC_OUTSIDE_MARGIN of the feasible set (else fmpc_outside_k called it
   outside): the solve's own rounding may have proved infeasibility, as at
   the paper store's facet points within float's resolution of the feasible
   set's boundary (a dual ray at a row violated by 1e-4 where the working
   rows are nearly dependent). The QP with every row relaxed by that margin,
   d_j + FMPC_OUTSIDE_MARGIN |M_j| (x moved by at most the margin, in the
   rows' units), is feasible there; its optimum lies within about the margin
   of x's, and its set, or one near it where more rows are tight than it
   holds, is tested at x itself by fmpc_degenerate_sets, exactly, as after
   a feasible solve. So the answer is certified at x as any other, and the
   relaxation only names the candidates. The region holding x, its KKT point
   in *sp; else -1 (the sets tested offered to near). Session 32: in place
   of the walk along a segment from the seed cell's centre, which answered
   2 of the 42,550 queries of scripts/embedded.sh, each after 13 crossings
   (250,000 instructions as the bound counts them); this answers those 2
   and 2 more that float called outside. */
static int32_t fmpc_within_margin(const fmpc_real* x, fmpc_rhs* d, fmpc_nearest* near,
                                  fmpc_kkt* sp, int32_t* left) {
  fmpc_rhs relaxed;
  fmpc_kkt s;
  int j;
  fmpc_d_all(d);
  relaxed = *d;
  for (j = 0; j < FMPC_M; ++j) relaxed.v[j] += FMPC_OUTSIDE_MARGIN * fmpc_Mnorm[j];
  s.k = 0;
  if (fmpc_qp(&relaxed, &s, 0, left) != 1) return -1;
  return fmpc_degenerate_sets(&s, x, d, near, sp, left);
}

/* After the QP (qp: 1 optimal, its set in *s; else infeasible or out of
   its allowance, the set it ended on in *s): the region holding x, or -1.
   The optimal set, or one near it where more rows are tight than it holds,
   is the region; after an infeasible solve, the set it ended on or that set
   with a row more; else, as the library, the least violated region tried
   within the loose tolerance k->tol; else, where the solve proved x
   infeasible, a region the QP relaxed by K's margin names, exactly or
   loosely. */
static int32_t fmpc_after_qp(int qp, fmpc_kkt* s, const fmpc_real* x, fmpc_rhs* d,
                             fmpc_nearest* near, const fmpc_k_side* k, fmpc_kkt* sp,
                             int32_t* left) {
  fmpc_real best = 1e30f;
  int32_t r, best_r;
  if (qp != 1 && s->k <= FMPC_NZ) {
    r = fmpc_offer_ended_on(s, x, d, near, sp, left);
    if (r >= 0) return r;
  } else {
    r = fmpc_degenerate_sets(s, x, d, near, sp, left);
    if (r >= 0) return r;
  }
  /* No region holds x exactly: as the library, the least violated region
     within the loose tolerance (in the library's units; lowest id on ties)
     answers, of those tried that came nearest. */
  best_r = fmpc_loose(near, 1e30f, k->tol, x, d, sp, &best, left);
  if (best_r >= 0 && best <= k->tol) return best_r;
  /* Last, where the solve proved x infeasible, the QP relaxed by K's
     margin names the candidates, tested exactly and offered to near; one
     of them may hold x loosely, as the loose answer then finds (session
     34: the Np = 2 store's state at X's bound x1 = -1.4 whose relaxed set
     was the library's region, held within 1.2e-6 in double, went on to be
     called outside). */
  if (qp == 0) {
    r = fmpc_within_margin(x, d, near, sp, left);
    if (r >= 0) return r;
    r = fmpc_loose(near, 1e30f, k->tol, x, d, sp, &best, left);
    return r >= 0 && best <= k->tol ? r : -1;
  }
  /* The QP proved x feasible and found its optimum, but no region tried
     holds x: the search's limits (FMPC_MAX_FLIPS, FMPC_MAX_TIGHT) left out
     the set the builder kept. The optimum is the law's value at x (the QP
     is strictly convex, so every region holding x gives it), so x is
     answered from it, not called outside, and named by the least violated
     region tried; where the precision's optimum is not accurate enough
     (FMPC_QP_ANSWERS 0: float), x is called outside. */
  if (FMPC_QP_ANSWERS && qp == 1 && best_r >= 0 && fmpc_spend(left, FMPC_COST_TEST)) {
    /* Its multipliers refined as a region's (the solve's own are off by
       its steps' round-off, in float by up to 5e-2 in v), its set factored
       in sorted order first (the solve's factor is in the order its rows
       entered). */
    if (!fmpc_factor(s)) return -1;
    fmpc_kkt_refine(s, d, FMPC_REFINE);
    *sp = *s;
    return best_r;
  }
  return -1;
}

/* The region holding x, or -1; *scanned set when the stored regions were
   tested (fmpc_stored_holding), so that fmpc_locate does not test them
   again. */
static int32_t fmpc_search(const fmpc_real* x, fmpc_rhs* d, int32_t hint, fmpc_kkt* sp,
                           int32_t* left, int* scanned) {
  fmpc_kkt s;
  fmpc_nearest near;
  fmpc_real best = 1e30f;
  fmpc_k_side k;
  int32_t r;
  near.n = 0;
  k.known = k.outside = 0;
  k.tol = FMPC_LIB_TOL;

  if (hint >= 0 && hint < FMPC_REGIONS) {
    r = hint;
  } else {
    /* The region beside x, else the seed grid's: the region at the centre
       of x's cell of X. */
    r = fmpc_near_seed(x);
    if (r < 0) r = fmpc_grid[fmpc_cell_of(x)];
  }
  r = fmpc_walk(r, x, d, &near, &k, sp, left);
  if (r >= 0) return r;
  /* The walk failed. Beyond a supporting half-space of the feasible set
     (by more than the margin), x is outside: no QP needed. */
  if (fmpc_outside_k(x, &k, left)) return -1;
  r = fmpc_stored_holding(x, d, sp, left);
  *scanned = 1;
  if (r >= 0) return r;
  /* Else a region the walk tried may hold x within the loose tolerance
     (a facet point of a thin region, which the walk's exact test calls
     outside by round-off): as the loose answer below, before
     the QP and its subset search pay for dozens of KKT solves. Only the
     regions within FMPC_LOOSE_RAW in the walk's units are scaled here (a
     KKT solve and six more each); the answer below scales every one. */
  r = fmpc_loose(&near, FMPC_LOOSE_RAW, k.tol, x, d, sp, &best, left);
  if (r >= 0 && best <= k.tol) return r;
  /* Else the QP names the optimal active set; it or a set one move away is
     the region. */
  return fmpc_after_qp(fmpc_qp_beside(&near, x, d, &s, left), &s, x, d, &near, &k, sp, left);
}

/* The region holding x (fmpc_search), or the stored region that holds it
   exactly where the one found is another: a region beside a sliver holds
   x by its float test within float's resolution of the sliver's facet,
   where the sliver's law is already up to 3e-3 away (the paper's store).
   The hub is no sliver's neighbour (it has no active row, a sliver nine),
   so the states it holds, most of X, skip the boxes, as do the states
   beyond the box of them all (fmpc_st_all) and those whose failed walk
   has tested the stored regions already (none held x). */
static int32_t fmpc_locate(const fmpc_real* x, fmpc_rhs* d, int32_t hint, fmpc_kkt* sp,
                           int32_t* left) {
  int scanned = 0;
  const int32_t r = fmpc_search(x, d, hint, sp, left, &scanned);
#if FMPC_STORED
  if (r >= 0 && !scanned && r != FMPC_HUB && fmpc_in_box(fmpc_st_all, x) && fmpc_stored(r) < 0) {
    fmpc_kkt t;
    const int32_t in = fmpc_stored_holding(x, d, &t, left);
    if (*left < 0) return -1; /* out of its allowance: outside, as anywhere */
    if (in >= 0) {
      *sp = t;
      return in;
    }
  }
#endif
  return r;
}

/* fmpc_evaluate with *left the instructions left of the query's allowance
   (-1 when it ran out), as fmpc_spend keeps it. */
static int fmpc_evaluate_left(const fmpc_real x[6], fmpc_real psi, int32_t hint,
                              fmpc_output* out, int32_t* left) {
  fmpc_rhs d;
  fmpc_real xq[6];
  fmpc_kkt s;
  int32_t r;
  int i, clipped = 0, worst;
  for (i = 0; i < 6; ++i) {
    if (!(x[i] - x[i] == 0)) return FMPC_INVALID; /* NaN or infinite */
  }
  if (!(psi - psi == 0)) return FMPC_INVALID;
  /* X is a box. A state beyond it by at most the library's tolerance
     (FMPC_LIB_TOL: x and X's bounds compare exactly, no rounding to
     forgive) is located at its nearest point of X (as the library's least
     violated region holds that point), and the law is evaluated at the
     state itself. */
  for (i = 0; i < 6; ++i) {
    xq[i] = x[i];
    if (x[i] < fmpc_xlo[i] - FMPC_LIB_TOL || x[i] > fmpc_xhi[i] + FMPC_LIB_TOL)
      return FMPC_OUTSIDE;
    if (x[i] < fmpc_xlo[i]) xq[i] = fmpc_xlo[i];
    if (x[i] > fmpc_xhi[i]) xq[i] = fmpc_xhi[i];
    clipped |= xq[i] != x[i];
  }
  if (*left < 0) return FMPC_OUTSIDE;
  fmpc_rhs_at(&d, xq);
  r = fmpc_locate(xq, &d, hint, &s, left);
  if (r < 0) return FMPC_OUTSIDE;
  if (clipped) {
    if (!fmpc_spend(left, fmpc_cost_test(r) + FMPC_COST_SCALED)) return FMPC_OUTSIDE;
    fmpc_rhs_at(&d, x);
    (void)fmpc_violation(r, x, &d, &s, &worst, 0, left);
    if (!(fmpc_scaled_violation(r, x, &d, &s, 0) <= FMPC_LIB_TOL)) return FMPC_OUTSIDE;
  }
  fmpc_answer(r, x, psi, &s, out);
  return FMPC_OK;
}

/* Every query pays for the start beside x and the answer (the entry checks
   included), whether it gets that far or not; one that ran out is counted
   its whole allowance (a negative max_instructions is none). */
int fmpc_evaluate_within(const fmpc_real x[6], fmpc_real psi, int32_t hint,
                         int32_t max_instructions, fmpc_output* out, fmpc_spending* spending) {
  const int32_t allowance = max_instructions < 0                       ? 0
                            : max_instructions < FMPC_MAX_INSTRUCTIONS ? max_instructions
                                                                       : FMPC_MAX_INSTRUCTIONS;
  int32_t left = allowance < FMPC_COST_ALWAYS ? -1 : allowance - FMPC_COST_ALWAYS;
  const int status = fmpc_evaluate_left(x, psi, hint, out, &left);
  if (spending) {
    spending->out_of_allowance = left < 0;
    spending->spent = left < 0 ? allowance : allowance - left;
  }
  return status;
}

int fmpc_evaluate(const fmpc_real x[6], fmpc_real psi, int32_t hint, fmpc_output* out) {
  return fmpc_evaluate_within(x, psi, hint, FMPC_MAX_INSTRUCTIONS, out, 0);
}
)C";
