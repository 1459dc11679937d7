// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// Each step the stated bound counts, run on its longest path for one region
// at one state: compiled only into scripts/embedded.sh's build with step
// marks (FMPC_LONGEST_PATHS), never into flight code.
static const char* const kCRuntimeLongestPaths = R"C(
#ifdef FMPC_LONGEST_PATHS
/* Runs, for region r at x (a state r holds or nearly holds: its centre, a
   point just inside a facet), every step the bound counts once more on the
   longest path it can take there, so that the step marks time each step's
   worst case at every region (scripts/embedded.sh runs it at each region's
   centre and facet point), not only where the queries happened to take it:
   - every step starts with d(x) formed afresh (a step that finds rows of
     d known is shorter by their products);
   - a region test both ways: steering (at a state within FMPC_STEER_TOL of
     r's boundary it scans the facets unrefined, refines, and scans again)
     and refined (the answer's), and the loose answer's refinement of a
     steering test's KKT point;
   - the scaled test, a find of r's own set, the move across each of r's
     facets, K's half-spaces (x inside K: none breaks the loop), the start
     beside x;
   - the answer at psi and at huge yaws (fmpc_evaluate takes any finite
     psi, and its reduction must cost the same at every one);
   - a cold QP at x, each iteration marked.
   0 where r is no region or its set is dependent (nothing run past the
   test); else 1, or 2 when x lay within FMPC_STEER_TOL of r's boundary, so
   that the steering test took its longest way (refined and scanned twice). */
int fmpc_longest_paths(int32_t r, const fmpc_real x[6], fmpc_real psi);
int fmpc_longest_paths(int32_t r, const fmpc_real x[6], fmpc_real psi) {
  static const fmpc_real angles[] = {(fmpc_real)3.0e38, (fmpc_real)-7.7e37, (fmpc_real)1.0e10,
                                     (fmpc_real)-4.0e4};
  fmpc_rhs d;
  fmpc_kkt s, qp;
  fmpc_output out;
  uint8_t facet[8 * FMPC_FBYTES];
  int32_t left = FMPC_MAX_INSTRUCTIONS;
  fmpc_real top, gain;
  int worst, f, nf, a;
  if (r < 0 || r >= FMPC_REGIONS) return 0;
  fmpc_rhs_at(&d, x);
  (void)fmpc_violation(r, x, &d, &s, &worst, 1, &left);
  fmpc_rhs_at(&d, x);
  top = fmpc_violation(r, x, &d, &s, &worst, 0, &left);
  if (top > 1e29f) return 0;
  fmpc_rhs_at(&d, x);
  (void)fmpc_violation(r, x, &d, &qp, &worst, 1, &left);
  fmpc_rhs_at(&d, x);
  fmpc_refine_kept(&qp, &d);
  (void)fmpc_find(s.rows, s.k);
  nf = fmpc_rows_of(fmpc_record(r) + FMPC_ABYTES, FMPC_FBYTES, facet);
  for (f = 0; f < nf; ++f) (void)fmpc_across(r, &s, facet[f]);
  fmpc_rhs_at(&d, x);
  (void)fmpc_scaled_violation(r, x, &d, &s, &gain);
  fmpc_answer(r, x, psi, &s, &out);
  for (a = 0; a < (int)(sizeof angles / sizeof angles[0]); ++a)
    fmpc_answer(r, x, angles[a], &s, &out);
  (void)fmpc_beyond_k(x);
  (void)fmpc_near_seed(x);
  fmpc_rhs_at(&d, x);
  qp.k = 0;
  (void)fmpc_qp(&d, &qp, 0, &left);
  return top > -FMPC_STEER_TOL && top < FMPC_STEER_TOL ? 2 : 1;
}
#endif
)C";
