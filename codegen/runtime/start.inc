// Part of the fixed C of the exported controller; c_export.cpp writes the
// parts, in the order codegen/runtime/parts.inc lists them, after the tables.
// Where walks start: x's seed-grid cell, and the region whose centre lies
// beside x.
static const char* const kCRuntimeStart = R"C(
/* x's cell of the seed grid over X. */
static int32_t fmpc_cell_of(const fmpc_real* x) {
  int32_t cell = 0;
  int i;
  for (i = 0; i < 6; ++i) {
    int c = (int)((x[i] - fmpc_xlo[i]) * fmpc_grid_scale[i]);
    c = c < 0 ? 0 : (c >= FMPC_GRID ? FMPC_GRID - 1 : c);
    cell = cell * FMPC_GRID + c;
  }
  return cell;
}

/* The region whose centre lies beside x, to start the walk from (the small
   regions crowd near the corners of X, where the seed grid's regions are
   about ten facets away): x quantized as the exporter quantized the
   centres, one descent of the k-d tree (in heap order: FMPC_NEAR_LEAVES
   leaves, a tenth more than the centres, at depth FMPC_NEAR_DEPTH or one
   less), and the leaf's centre taken if it lies within FMPC_NEAR_DIST of x
   (in 1/256 of X's sides). -1 where none does, or no centre lies in x's
   cell of the occupancy grid (no descent): there, about the unconstrained
   region, the seed grid's start is better. */
static int32_t fmpc_seed_beside(const fmpc_real* x) {
  uint16_t q[6];
  uint32_t cell = 0, node = 1, r;
  int32_t dist2 = 0;
  int i;
  for (i = 0; i < 6; ++i) {
    /* In float in both precisions, step by step as the exporter
       quantized the centres (session 36: float quantized its own x, the
       exporter the centres in double, a unit apart at a cut, and 420
       fewer of the paper store's region centres started in their own
       region). */
    float t = ((float)x[i] - (float)fmpc_xlo[i]) * (float)fmpc_near_scale[i];
    t = t < 0 ? 0 : (t > 65535.0f ? 65535.0f : t);
    q[i] = (uint16_t)(t + 0.5f);
    cell = cell * FMPC_NEAR_OCCUPANCY + (((uint32_t)q[i] * FMPC_NEAR_OCCUPANCY) >> 16);
  }
  if (!((fmpc_near_occupied[cell >> 3] >> (cell & 7u)) & 1u)) return -1;
  for (i = 0; i < FMPC_NEAR_DEPTH && node < FMPC_NEAR_LEAVES; ++i) {
    const unsigned axis = (fmpc_near_dim[node >> 1] >> ((node & 1u) * 4u)) & 15u;
    node = 2u * node + (q[axis] >= fmpc_near_cut[node] ? 1u : 0u);
  }
  r = fmpc_near_leaf[node - FMPC_NEAR_LEAVES];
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
)C";
