// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// The KKT system of an active set in least-distance form: its state (fmpc_kkt),
// M by its nonzeros, the right-hand sides d(x) = w + D x formed when first
// needed, the Cholesky factor of the Gram matrix from W = M M', its solves
// and their refinement.
static const char* const kCRuntimeKkt = R"C(
/* Step marks: scripts/embedded.sh builds the controller a second time with
   FMPC_MARK defined, to time each step the stated bound counts on the board
   (the per-step costs of codegen/worst_case.hpp's step_limits, named as
   these steps and in their order, are checked against them);
   otherwise they compile to nothing. phase 1 starts a step, 0 ends it, 2
   ends one and starts the next (the QP's iterations). */
#ifdef FMPC_MARK
void fmpc_mark(int step, int phase);
#define FMPC_MARKED 1
#else
#define FMPC_MARK(step, phase) ((void)0)
#define FMPC_MARKED 0
#endif
enum {
  FMPC_STEP_TEST,           /* a region tested at x: a KKT solve and its facets */
  FMPC_STEP_FIND,           /* an active set's mask built and found */
  FMPC_STEP_MOVE,           /* the walk's move: the region across a facet */
  FMPC_STEP_SCALED,         /* a region's violation in the library's units */
  FMPC_STEP_QP_ITERATION,   /* one iteration of the dual QP */
  FMPC_STEP_K_ROWS,         /* the supporting half-spaces of K, all of them */
  FMPC_STEP_ANSWER,         /* the answer in the region found */
  FMPC_STEP_NEAR_SEED,      /* the start beside x */
  FMPC_STEP_REFINE,         /* a KKT point's refinement for the loose answer */
  FMPC_STEP_STORED_TEST,    /* a stored region tested at x, by its stored rows */
  FMPC_STEP_TEST_ROWS,      /* a region test as above, by its active rows: 0 to FMPC_NZ */
  /* a steering test up to its decision to refine, by its active rows */
  FMPC_STEP_STEER_ROWS = FMPC_STEP_TEST_ROWS + FMPC_NZ + 1,
  FMPC_STEPS = FMPC_STEP_STEER_ROWS + FMPC_NZ + 1
};

/* A query's instructions left, as the stated bound counts them (the costs
   FMPC_COST_*, codegen/worst_case.hpp): fmpc_evaluate_within starts each
   query with its allowance (at most FMPC_MAX_INSTRUCTIONS) less what it
   always pays (FMPC_COST_ALWAYS: the start beside x and the answer), and
   every search, and the re-test of a state clipped into X, pays a step's
   cost before it takes the step. A step the rest cannot pay for forfeits
   it (*left becomes -1, out of allowance): every search stops there, the
   not-found way (as at its own limits), so no query takes more than its
   allowance. scripts/embedded.sh's build with step marks defines FMPC_PAID
   too, to time what runs between one payment and the next (each step's
   work and the searches' own between steps) against what was paid. */
#ifdef FMPC_PAID
void fmpc_paid(int32_t cost);
#else
#define FMPC_PAID(cost) ((void)0)
#endif
static int fmpc_spend(int32_t* left, int32_t cost) {
  if (*left < cost) {
    *left = -1;
    return 0;
  }
  *left -= cost;
  FMPC_PAID(cost);
  return 1;
}
/* ---- fixed code: point location and the law (flatmpc export) ---- */
/* The loop limits FMPC_MAX_* and FMPC_NEAREST are written above from
   codegen/worst_case.hpp, which states the bound they give. */


/* Loops over at most FMPC_NZ rows, unrolled by GCC (session 31: the loop
   overhead was half of a region test's instructions); the order of every
   sum is the loop's, so each result is the same to the bit. */
#if defined(__GNUC__) && !defined(__clang__)
#define FMPC_UNROLL _Pragma("GCC unroll 12")
#else
#define FMPC_UNROLL
#endif

typedef struct {
  int32_t k;                              /* active rows */
  uint8_t rows[FMPC_NZ];                  /* sorted row ids (< FMPC_M) */
  fmpc_real chol[FMPC_NZ * FMPC_NZ];      /* Cholesky factor of M_A M_A' */
  fmpc_real lam[FMPC_NZ];
  fmpc_real u[FMPC_NZ];
  int32_t partial; /* its multipliers not refined: a walk step's test of a region it leaves */
  /* The facets its last scan found violated at x, as a mask of rows
     (fmpc_facet_top; none for the hub and the stored regions), and their
     number: the walk flips them all at once where there are several
     (fmpc_flipped). */
  uint8_t over[FMPC_ABYTES];
  int32_t nover;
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

/* Row i of M times v (fmpc_mrow_dot) and v -= a times row i
   (fmpc_mrow_sub) are written out by the exporter, M's nonzeros as
   constants; v += a times row i is v -= (-a) times it, to the bit. */
static void fmpc_mrow_add(int i, fmpc_real a, fmpc_real* v) { fmpc_mrow_sub(i, -a, v); }

/* The right-hand sides d(x) = w + D x, each computed when first needed (a
   region needs its active and facet rows: about a third of them). In
   float, a row the refinement or a slack near 0 reads is made exact
   (fmpc_d_exact, session 35): w_j and D_j x cancel to a small d_j where
   constraints are active, and float's own sum of them was off by enough
   that, amplified by an ill-conditioned set's multipliers, a region test
   at a state the region holds read it outside by up to 0.49. known[j]: 0
   not yet, 1 in float, 2 exact. */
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

#if FMPC_FLOAT
/* (hi + lo) + (p + pl) (s + t) over 6 terms, in about twice float's
   precision: each product p s exact (the fused multiply-add gives its
   rounding error), the sum carried as two floats (two-sum), the terms of
   the lo parts in float. Exact only as written: compiled without
   contraction (-std=c99 or -ffp-contract=off, never -ffast-math). The
   stored regions' rows and laws (a stored region is a sliver 0.9 long and
   5e-7 thin, with gains of 1e5: float's own sums lose the facet and the
   law) and d's exact rows. */
static fmpc_real fmpc_dot6_twofold(fmpc_real hi, fmpc_real lo, const fmpc_real* p,
                                   const fmpc_real* pl, const fmpc_real* s, const fmpc_real* t) {
  fmpc_real sum = hi, rest = lo;
  int i;
  for (i = 0; i < 6; ++i) {
    const fmpc_real q = p[i] * s[i], n = sum + q, z = n - sum;
    rest += ((sum - (n - z)) + (q - z)) + FMPC_FMA(p[i], s[i], -q) + p[i] * t[i] + pl[i] * s[i];
    sum = n;
  }
  return sum + rest;
}

/* d_j exact: w_j + D_j x from the tables' float parts and their low parts
   (fmpc_w_lo, fmpc_D_lo), rounded to float once; it replaces float's own
   d_j for every later reader. */
static fmpc_real fmpc_d_exact(fmpc_rhs* d, int j) {
  static const fmpc_real none[6] = {0, 0, 0, 0, 0, 0}; /* x is a float: no low part */
  if (d->known[j] != 2) {
    d->v[j] = fmpc_dot6_twofold(fmpc_w[j], fmpc_w_lo[j], &fmpc_D[j * 6], &fmpc_D_lo[j * 6], d->x,
                                none);
    d->known[j] = 2;
  }
  return d->v[j];
}
#endif

/* Every row of d known: the QP's scans and the subset search's tight rows
   read them all (d->v). */
static void fmpc_d_all(fmpc_rhs* d) {
  int i;
  for (i = 0; i < FMPC_M; ++i) (void)fmpc_d(d, i);
}

/* Factors the Gram matrix of the rows in s->rows; 0 when they are dependent. */
static int fmpc_factor(fmpc_kkt* s) {
  int i, j, l;
  const int k = s->k;
  for (i = 0; i < k; ++i) {
    for (j = 0; j <= i; ++j) {
      fmpc_real v = fmpc_W[s->rows[i] * FMPC_M + s->rows[j]];
      FMPC_UNROLL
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
    FMPC_UNROLL
    for (l = 0; l < i; ++l) v -= s->chol[i * FMPC_NZ + l] * r[l];
    r[i] = v / s->chol[i * FMPC_NZ + i];
  }
  for (i = k - 1; i >= 0; --i) {
    fmpc_real v = r[i];
    FMPC_UNROLL
    for (l = i + 1; l < k; ++l) v -= s->chol[l * FMPC_NZ + i] * r[l];
    r[i] = v / s->chol[i * FMPC_NZ + i];
  }
}

/* (M_A u)_i for u = -M_A' lam, from the Gram table W = M M'. */
static fmpc_real fmpc_row_times_u(const fmpc_kkt* s, int j) {
  const fmpc_real* w = &fmpc_W[j * FMPC_M];
  fmpc_real v = 0;
  int i;
  FMPC_UNROLL
  for (i = 0; i < s->k; ++i) v -= s->lam[i] * w[s->rows[i]];
  return v;
}

/* u = -M_A' lam, the plan of the multipliers in s. */
static void fmpc_plan(const fmpc_kkt* s, fmpc_real* u) {
  int i, c;
  for (c = 0; c < FMPC_NZ; ++c) u[c] = 0;
  for (i = 0; i < s->k; ++i) fmpc_mrow_sub(s->rows[i], s->lam[i], u);
}

/* Row j's residual M_j u - d_j; in float against d_j exact
   (fmpc_d_exact), so that iterative refinement converges to the
   multipliers of d's exact value, not of float's sum of w and D x
   (session 35). */
static fmpc_real fmpc_residual(int j, const fmpc_real* u, fmpc_rhs* d) {
#if FMPC_FLOAT
  const fmpc_real dj = fmpc_d_exact(d, j);
#else
  const fmpc_real dj = fmpc_d(d, j);
#endif
  return fmpc_mrow_dot(j, u) - dj;
}

/* Refines the multipliers of s from the residual of M_A u = d_A (steps
   times). The residual comes from u itself (rows of M), not from the rounded
   Gram table: the plan is formed from u, and in float the two differ by more
   than an ill-conditioned set tolerates. */
static void fmpc_kkt_refine(fmpc_kkt* s, fmpc_rhs* d, int steps) {
  fmpc_real e[FMPC_NZ];
  int i, step;
  for (step = 0; step < steps; ++step) {
    fmpc_plan(s, s->u);
    for (i = 0; i < s->k; ++i) e[i] = fmpc_residual(s->rows[i], s->u, d);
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
)C";
