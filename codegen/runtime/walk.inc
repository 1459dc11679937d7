// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// The facet walk and its helpers: the nearest regions kept for the loose
// answer, the detour at a shared facet, the subset search at a degenerate
// optimum.
static const char* const kCRuntimeWalk = R"C(
/* The regions tried that came closest to holding x (smallest raw
   violation), for the loose answer, each with the KKT point at x its test
   left (session 31: the loose answer tested each again). */
typedef struct {
  int32_t n;
  int32_t region[FMPC_NEAREST];
  fmpc_real raw[FMPC_NEAREST];
  fmpc_kkt kkt[FMPC_NEAREST];
} fmpc_nearest;

static void fmpc_offer(fmpc_nearest* near, int32_t r, fmpc_real raw, const fmpc_kkt* s) {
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
  near->kkt[at] = *s;
}

/* A KKT point a walk step's test left unrefined (s->partial), refined as
   the test refines one, marked as a step. */
static void fmpc_refine_kept(fmpc_kkt* s, fmpc_rhs* d) {
  FMPC_MARK(FMPC_STEP_REFINE, 1);
  fmpc_kkt_refine(s, d, FMPC_REFINE);
  FMPC_MARK(FMPC_STEP_REFINE, 0);
  s->partial = 0;
}

/* Kept region i's violation in the library's units, in *v, at the KKT point
   its test left, refined first where that test did not refine it (the
   refined point kept in near, as a test again would give it to the bit);
   the refinement and the scaled test paid from *left. 0 when *left cannot
   pay. */
static int fmpc_kept_scaled(fmpc_nearest* near, int i, const fmpc_real* x, fmpc_rhs* d,
                            int32_t* left, fmpc_real* v) {
  fmpc_kkt* s = &near->kkt[i];
  if (!fmpc_spend(left, (s->partial ? FMPC_COST_REFINE : 0) + FMPC_COST_SCALED)) return 0;
  if (s->partial) fmpc_refine_kept(s, d);
  {
    fmpc_real gain;
    *v = fmpc_scaled_violation(near->region[i], x, d, s, &gain);
#if FMPC_FLOAT
    /* Held within the loose tolerance, a region answers with its law's
       value at x, about its gains times the violation off the value at
       its nearest point: one whose law would be off by more than
       FMPC_LOOSE_LAW answers no state loosely (session 35: a state of the
       paper's store 1e-6 beyond a region of gains 2,000 was answered 2.2e-3
       off in v, as its float violation lay just within the tolerance). */
    if (*v > 0 && *v * gain > FMPC_LOOSE_LAW) *v = 1e30f;
#else
    (void)gain;
#endif
  }
  return 1;
}

#if FMPC_FLOAT
/* The walk is about to go back over a facet: x lies on it within float's
   resolution, where a facet point's region and the one beside it can each
   call x outside by round-off, and the walk goes on around the corner to
   its limit before the loose answer (fmpc_loose) takes one of them. So the
   least violated region it has tried, in the walk's units (within
   FMPC_LOOSE_RAW; not a stored one, whose test has no rounding to forgive),
   answers at once where it holds x within the loose tolerance in the
   library's units (K's side of x found first, as the loose answer's; the
   refinement and the scaled test paid, the refined point kept in near).
   Only at the walk's first turn back, and only one region: in session 33's
   measurements a check at every turn, or of every region kept (as the
   loose answer after a failed walk), paid more than it saved, and one
   after a fixed number of steps answered a sliver's centre by the region
   beside it, its law 1.4e-3 off. Float only: double's test decides as the
   library's, which answers a region holding x exactly before any region
   holding it loosely. */
static int32_t fmpc_loose_at_turn(fmpc_nearest* near, const fmpc_real* x, fmpc_rhs* d,
                                  fmpc_k_side* k, fmpc_kkt* sp, int32_t* left) {
  int i, at = -1;
  fmpc_real v;
  for (i = 0; i < near->n; ++i) {
    if (near->raw[i] <= FMPC_LOOSE_RAW && fmpc_stored(near->region[i]) < 0 &&
        (at < 0 || near->raw[i] < near->raw[at]))
      at = i;
  }
  if (at < 0 || fmpc_outside_k(x, k, left)) return -1;
  if (!fmpc_kept_scaled(near, at, x, d, left, &v) || !(v <= k->tol)) return -1;
  *sp = near->kkt[at];
  return near->region[at];
}
#endif

/* The walk went back and forth over facet row j of region r (active set
   in s): the facet is shared with several regions, and the one named across
   is not on x's side. The regions two rows away across it (r's set with j
   and one more of its active or facet rows toggled, at most FMPC_NZ active;
   at most FMPC_MAX_DETOUR_TESTS regions, each set's find and each test
   paid from *left) are tried: the one holding x (its KKT point in *sp,
   *holds set), else the least violated one to walk on from (not r or
   avoid), else -1. */
static int32_t fmpc_two_row_move(int32_t r, const fmpc_kkt* s, int j, const fmpc_real* x,
                                 fmpc_rhs* d, int32_t avoid, fmpc_nearest* near, fmpc_kkt* sp,
                                 int* holds, int32_t* left) {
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
    int k;
    fmpc_real v;
    /* Every row considered is paid for (a find's worth) before its set
       is built, as the bound counts them: a set too large to be a region
       has cost its count of rows by then. */
    if (!fmpc_spend(left, FMPC_COST_FIND)) break;
    if (o == j) continue;
    for (l = 0; l < FMPC_ABYTES; ++l) q[l] = rec[l];
    q[j / 8] ^= (uint8_t)(1u << (j % 8));
    q[o / 8] ^= (uint8_t)(1u << (o % 8));
    k = fmpc_mask_rows(q);
    if (k > FMPC_NZ) continue;
    cand = fmpc_find_mask(q);
    if (cand < 0 || cand == avoid) continue;
    if (!fmpc_spend(left, fmpc_cost_steer_rows[k])) break;
    ++tests;
    v = fmpc_violation(cand, x, d, &t, &worst, 1, left);
    if (*left < 0) break;
    if (v <= FMPC_HOLD_TOL) {
      *sp = t;
      *holds = 1;
      return cand;
    }
    fmpc_offer(near, cand, v, &t);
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
   FMPC_MAX_SUBSET_TESTS of them stored regions, each tested (each find and
   test paid from *left). The region that holds x exactly, its KKT point in
   *sp; else -1, the others offered to near. */
static int32_t fmpc_degenerate_sets(const fmpc_kkt* opt, const fmpc_real* x, fmpc_rhs* d,
                                    fmpc_nearest* near, fmpc_kkt* sp, int32_t* left) {
  fmpc_kkt s;
  int i, worst, tests = 0;
  uint8_t tight[FMPC_MAX_TIGHT];
  int nt = 0, flips;
  uint32_t mask;
  uint8_t in_opt[FMPC_MAX_TIGHT]; /* tight row i is in the QP's own set */
  fmpc_real viol[FMPC_M];
  /* The scan of the rows for the tight ones is paid for as a QP
     iteration (a step and this very scan). */
  if (!fmpc_spend(left, FMPC_COST_QP_ITERATION)) return -1;
  fmpc_d_all(d);
  fmpc_qp_violations(opt->u, d->v, viol);
  for (i = 0; i < FMPC_M && nt < FMPC_MAX_TIGHT; ++i) {
    if (-viol[i] <= FMPC_TIGHT_TOL) tight[nt++] = (uint8_t)i;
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
    /* Every set built is paid for, a find's worth, stored or too large. */
    if (!fmpc_spend(left, FMPC_COST_FIND)) return -1;
    for (i = 0; i < nt; ++i) {
      /* mask 0 is the QP's own set; other masks flip rows of it. */
      if (((mask >> i) & 1u) ? !in_opt[i] : in_opt[i]) rows[k++] = tight[i];
    }
    if (k > FMPC_NZ) continue;
    cand = fmpc_find(rows, k);
    if (cand < 0) continue;
    if (tests == FMPC_MAX_SUBSET_TESTS || !fmpc_spend(left, fmpc_cost_test_rows[k])) return -1;
    ++tests;
    v = fmpc_violation(cand, x, d, &s, &worst, 0, left);
    if (v <= FMPC_HOLD_TOL) {
      *sp = s;
      return cand;
    }
    fmpc_offer(near, cand, v, &s);
  }
  return -1;
}

/* The walk's move from region r, whose test left its KKT point in s and
   its most violated facet worst: where two or more facets are violated,
   the set with all of them flipped at once, if it is a region other than
   prev (fmpc_flipped, session 36); else the move rule's region across
   worst, paid as a find more from *left where the flipped set was looked
   up (-1 where none, or where *left cannot pay: then *left is -1). */
static int32_t fmpc_move(int32_t r, const fmpc_kkt* s, int worst, int32_t prev, int32_t* left) {
  const int32_t flipped = s->nover >= 2 ? fmpc_flipped(r, s, prev) : -1;
  if (flipped >= 0) return flipped;
  if (s->nover >= 2 && !fmpc_spend(left, FMPC_COST_FIND)) return -1;
  return fmpc_across(r, s, worst); /* -1 where worst is -1 (no facet) */
}

/* The walk from region r across the most violated facet (at most
   FMPC_MAX_WALK steps, a test and a move (and a find, where the set
   with every violated facet flipped is no region) each paid from *left, and
   FMPC_MAX_DETOURS detours): the region that holds x (in float, at its
   first turn back, perhaps loosely: fmpc_loose_at_turn, which may find
   K's side of x in *ks), its KKT point in *sp; -1 when the walk fails, the
   regions it tried offered to near. */
static int32_t fmpc_walk(int32_t r, const fmpc_real* x, fmpc_rhs* d, fmpc_nearest* near,
                         fmpc_k_side* ks, fmpc_kkt* sp, int32_t* left) {
  fmpc_kkt s;
  int32_t prev = -1;
  int step, worst, detours = 0;
#if FMPC_FLOAT
  int turned = 0; /* the walk has turned back once (fmpc_loose_at_turn) */
#endif
  int32_t seen_r[FMPC_MAX_WALK], seen_prev[FMPC_MAX_WALK];
  uint8_t seen_detours[FMPC_MAX_WALK];
  for (step = 0; step < FMPC_MAX_WALK && r >= 0; ++step) {
    fmpc_real v;
    int32_t next;
    int k, steer, again = 0;
    /* A walk's next step depends on x, r, the region it came from and the
       detours taken only, so a state seen before is a loop: from there the
       walk repeats itself (offering nothing new) until its limit. With no
       detour left, a region seen before is one (session 32): its move is
       then the region across its most violated facet, whichever region the
       walk came from (but where the set with all its violated facets
       flipped is that region: fmpc_flipped), and that region was seen too
       (the move it made before, or the region it came from where that
       move led back and a detour was taken), so every region after it has
       most often been tested at x already, and none held x. Until then,
       the walk of a facet point its first region holds within float's
       resolution went round a cycle of 18 regions nearly twice, to its
       limit (counted 470,630; 303,080 in session 32). */
    for (k = 0; k < step; ++k) {
      again |= seen_r[k] == r && ((seen_prev[k] == prev && seen_detours[k] == detours) ||
                                  detours == FMPC_MAX_DETOURS);
    }
    steer = !FMPC_FLOAT || step > 0;
    if (again || !fmpc_spend(left, steer ? fmpc_cost_steer(r) : fmpc_cost_test(r))) break;
    seen_r[step] = r;
    seen_prev[step] = prev;
    seen_detours[step] = (uint8_t)detours;
    /* In float the first region, most often the one holding x (the start
       beside x starts 98 % of the paper store's region centres in their
       own), is tested refined: float's unrefined reading of an
       ill-conditioned set can be off by 0.1, and the walk then left the
       region that holds x for the QP and every fallback after it (session
       35: 28 of 42,550 queries of scripts/embedded.sh). Double's reading
       decides as the refined one. */
    v = fmpc_violation(r, x, d, &s, &worst, steer, left);
    if (*left < 0) break; /* its refinement could not be paid */
    if (v <= FMPC_HOLD_TOL) {
      *sp = s;
      return r;
    }
    fmpc_offer(near, r, v, &s);
    /* The move, paid after the test: a steering test that refines pays
       the rest of its cost in between (fmpc_violation). */
    if (!fmpc_spend(left, FMPC_COST_MOVE)) break;
    next = fmpc_move(r, &s, worst, prev, left);
    if (*left < 0) break;
#if FMPC_FLOAT
    if (next == prev && !turned) {
      const int32_t loose = fmpc_loose_at_turn(near, x, d, ks, sp, left);
      if (loose >= 0) return loose;
      if (ks->known && ks->outside) return -1; /* beyond K: outside every region */
    }
    turned |= next == prev;
#else
    (void)ks;
#endif
    if (next == prev && next >= 0 && detours < FMPC_MAX_DETOURS) {
      int holds;
      ++detours;
      next = fmpc_two_row_move(r, &s, worst, x, d, prev, near, sp, &holds, left);
      if (holds) return next;
    }
    if (next == prev) break; /* back and forth over one facet */
    prev = r;
    r = next;
  }
  return -1;
}
)C";
