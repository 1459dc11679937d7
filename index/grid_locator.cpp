#include "grid_locator.hpp"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <utility>
#include <vector>

#include "facet_walk.hpp"
#include "flatmpc/index/feasible_set_rows.hpp"
#include "flatmpc/index/parallel.hpp"
#include "line_walk.hpp"
#include "seed_tree.hpp"
#include "splitmix64.hpp"

namespace flatmpc::index::internal {
namespace {

// A coarse grid over X, each cell seeded with the region holding its centre
// (region 0, the unconstrained law, for most cells); a query tests the
// most common seed (the hub), then, when that does not hold it, its own
// cell's seed, and walks on from there. With a hint
// the walk starts there instead, as the walk locator's does, so one grid
// serves both kinds of query (the server keeps one table, not two).
//
// Why an exit table: just outside the unconstrained region the partition is
// an onion of thin layers, one more active constraint each, so a query there
// walked 4 to 8 steps from the seed whatever the grid's resolution (seeds of
// finer grids lie in the same big region). What tells the layers apart is
// how far the state lies beyond the seed's facet it leaves by. So each seed
// keeps, per facet and per depth beyond it, the region most sampled states
// there lie in (sampled in the cells the seed serves), and the walk goes on
// from that one. The table is small (region 0 has 36 facets), so it stays
// in cache.
class GridWalkLocator final : public Locator {
 public:
  explicit GridWalkLocator(const ExplicitMpc& mpc);
  std::string name() const override { return "grid"; }
  int locate(const StateVector& x, int hint, LocateStats* stats) const override;
  std::size_t memory_bytes() const override;

 private:
  static constexpr int kCellsPerAxis = 4;
  static constexpr int kCells = 4096;  // kCellsPerAxis^6
  // States sampled per cell to fill the exit table (fixed seeds).
  static constexpr int kExitSamples = 256;
  // Depths beyond a facet, each 1/32 of the narrowest cell side; deeper
  // states share the last.
  static constexpr int kExitDepths = 16;
  // How near (in X's sides) a region's centre must lie for the walk to
  // start from its region. Measured on the paper's store at two points of
  // every region (its centre, and one 90 % of the way from there to its
  // boundary): that region holds x at 99 % of the points within 0.001 of
  // it and at 3 % of those 0.01 to 0.03 away, but the walk from there is
  // short. The states in the thin layers about the hub, which the exit
  // table serves better, lie 0.44 from every centre (median; 99.7 % lie
  // beyond 0.1).
  static constexpr float kNearSeed = 0.1f;

  int cell_of(const StateVector& x) const;
  StateVector corner_of(int cell) const;  // the cell's lowest corner
  // The depth bucket of a violation > 0 (an infinite one goes last).
  int depth_of(float violation) const {
    const float t = violation * depth_per_unit_;
    return t < kExitDepths ? static_cast<int>(t) : kExitDepths - 1;
  }
  struct SeedEntry;
  int exit_region(const SeedEntry& e, const FacetWalk::Probe& p) const;
  // A sampled state of a cell: the seed's row it leaves by, how deep
  // beyond that row it lies, and the region that holds it.
  struct Vote {
    int row, depth, region;
  };
  // Per cell, its samples' votes, located in parallel (a walk each).
  std::vector<std::vector<Vote>> sample_exits(const std::vector<int>& seeds) const;
  // Fills facet_first_ and exit_ from the votes; each seed's first slot.
  std::map<int, std::int32_t> build_exit_table(const ExplicitMpc& mpc,
                                               const std::vector<int>& seeds);
  // Fills cell_entry_, entries_ and hub_.
  void index_cells(const std::vector<int>& seeds, const std::map<int, std::int32_t>& first_of_seed);

  // Starts loading region id's law record, which the caller reads after
  // locate() returns: where the walk's first region holds x (most states
  // near a region's centre) its misses overlap the region's test instead
  // of following it (per_region, 491 -> 90 ns for the law under a cache
  // flushed every hundred queries). Inlined early on purpose: GCC 12 finds
  // a function of prefetches alone free of side effects and drops calls to
  // it.
  [[gnu::always_inline]] void prefetch_law(int id) const {
    const char* rec = reinterpret_cast<const char*>(table_.law(id));
    for (std::size_t b = 0; b < LawRecord::kSize * sizeof(double); b += 64)
      __builtin_prefetch(rec + b);
    __builtin_prefetch(rec + LawRecord::kSize * sizeof(double) - 1);
  }

  // True where x lies beyond a supporting half-space of the feasible set
  // by more than kOutsideMargin: outside every region (feasible_set_rows.hpp).
  bool beyond_feasible_set(const StateVector& x) const;
  // The distance beyond a row of K (they are unit) past which a state is
  // taken to be outside. A region's rows can meet at so sharp an angle
  // that a state beyond K is within the boundary tolerance of all of them:
  // at states pushed 2e-6 beyond K's boundary, 16 of 1.24 million were
  // held so (a row of K violated by 1.2e-6, the region's by 4.9e-8). At
  // 1e-4 a region would have to be a thousand times sharper than that.
  // Uniform states outside the feasible set lie 0.046 beyond K's rows at
  // the median; 27 of 10,900 lie within 1e-4 or beyond no row found, and
  // go on to the segment walks and the R-tree as before.
  static constexpr double kOutsideMargin = 1e-4;

  const RegionTable& table_;
  std::unique_ptr<Locator> cold_;  // the R-tree, for walks that fail
  FacetWalk walk_;
  // Where the facet walk fails (it can loop or reach a dead end among thin
  // regions), the walk along a segment, which cannot: from the centre of
  // the region the facet walk ended at, else from the cell's centre. The
  // R-tree answers only where that gives up too.
  LineWalk line_;
  // Where regions crowd (near the corners of X, where the small regions
  // are), the region whose centre lies nearest x is a better start than the
  // cell's seed: a walk from there takes one or two steps, not ten.
  SeedTree near_;
  // K's supporting half-spaces, a row each: a, then b (a x <= b).
  Eigen::Matrix<double, Eigen::Dynamic, kStateDim + 1, Eigen::RowMajor> k_rows_;
  std::vector<std::uint8_t> centre_held_;  // per cell: its seed holds its centre
  StateVector lo_, width_, per_unit_;      // X's corner, cell sides, cells per unit
  // Per seed its first slot in facet_first_ (one per row of the seed), or
  // -1; slot -> first of kExitDepths regions in exit_, or -1.
  std::vector<std::int32_t> facet_first_, exit_;
  // What a query reads: per cell the index of its seed's (seed, first
  // slot) entry. A cold query reads one random cell, so the per-cell table
  // is what must stay in cache: 2 bytes a cell (8 KB) instead of a seed
  // and a slot of 4 bytes each (32 KB), which queries arriving among other
  // work missed on for most of a hundred queries.
  struct SeedEntry {
    std::int32_t seed, first;
  };
  std::vector<std::uint16_t> cell_entry_;
  std::vector<SeedEntry> entries_;
  // The seed of the most cells (region 0, the unconstrained law, on the
  // paper's store): tested first, before the cell is looked up, so a state
  // it holds (most states) touches no per-cell table at all.
  SeedEntry hub_{-1, -1};
  float depth_per_unit_ = 0.0f;
};

// The seed tree over the regions' centres (those the LP found), each
// tagged with where its region's rows are.
SeedTree seed_tree_of_centres(const ExplicitMpc& mpc, const LineWalk& line, const FacetWalk& walk) {
  std::vector<StateVector> points;
  std::vector<int> ids;
  std::vector<std::uint32_t> rows;
  for (int r = 0; r < mpc.num_regions(); ++r) {
    if (!line.has_centre(r)) continue;
    points.push_back(line.centre(r));
    ids.push_back(r);
    rows.push_back(walk.rows_of(r));
  }
  Eigen::VectorXd lo, hi;
  mpc.problem().mpc.X.axis_bounds(&lo, &hi);
  return SeedTree(points, ids, lo, hi, rows);
}

GridWalkLocator::GridWalkLocator(const ExplicitMpc& mpc)
    : table_(mpc.table()),
      cold_(make_locator("rtree", mpc)),
      walk_(mpc, *cold_),
      line_(mpc),
      near_(seed_tree_of_centres(mpc, line_, walk_)) {
  const std::vector<FeasibleSetRow> k = feasible_set_rows(mpc, line_.centres());
  k_rows_.resize(static_cast<Eigen::Index>(k.size()), kStateDim + 1);
  for (std::size_t i = 0; i < k.size(); ++i) k_rows_.row(static_cast<Eigen::Index>(i)) = k[i];
  static_assert(kCells == kCellsPerAxis * kCellsPerAxis * kCellsPerAxis * kCellsPerAxis *
                              kCellsPerAxis * kCellsPerAxis);
  Eigen::VectorXd lo, hi;
  mpc.problem().mpc.X.axis_bounds(&lo, &hi);
  lo_ = lo;
  width_ = (hi - lo) / kCellsPerAxis;
  per_unit_ = width_.cwiseInverse();
  depth_per_unit_ = static_cast<float>(32.0 / width_.minCoeff());
  std::vector<int> seeds(kCells, -1);
  centre_held_.assign(kCells, 0);
  for (int c = 0; c < kCells; ++c) {
    const StateVector centre = corner_of(c) + 0.5 * width_;
    const int id = cold_->locate(centre, -1, nullptr);
    seeds[c] = id >= 0 ? id : mpc.least_violated(centre);
    centre_held_[c] = id >= 0;
  }
  index_cells(seeds, build_exit_table(mpc, seeds));
}

StateVector GridWalkLocator::corner_of(int cell) const {
  StateVector corner;
  for (int d = 0; d < kStateDim; ++d, cell /= kCellsPerAxis) {
    corner(d) = lo_(d) + (cell % kCellsPerAxis) * width_(d);
  }
  return corner;
}

int GridWalkLocator::cell_of(const StateVector& x) const {
  int cell = 0;
  for (int d = kStateDim - 1; d >= 0; --d) {
    // Clamped before the conversion: a state far outside X (or a NaN) must
    // not overflow the int.
    const double t = (x(d) - lo_(d)) * per_unit_(d);
    const int i = t > 0.0 ? static_cast<int>(std::min(t, kCellsPerAxis - 1.0)) : 0;
    cell = cell * kCellsPerAxis + i;
  }
  return cell;
}

std::vector<std::vector<GridWalkLocator::Vote>> GridWalkLocator::sample_exits(
    const std::vector<int>& seeds) const {
  // Each cell's outcomes in its own slot, so the table does not depend on
  // the threads.
  std::vector<std::vector<Vote>> cell_votes(kCells);
  std::atomic<int> counter{0};
  run_on_threads(std::min(8, resolve_threads(0)), [&](bool) {
    for (int c; (c = counter.fetch_add(1)) < kCells;) {
      const int seed = seeds[c];
      if (seed < 0) continue;
      const StateVector corner = corner_of(c);
      SplitMix64 random(0x9e3779b97f4a7c15ULL ^ (static_cast<std::uint64_t>(c) << 32));
      for (int s = 0; s < kExitSamples; ++s) {
        StateVector x;
        for (int d = 0; d < kStateDim; ++d) x(d) = corner(d) + random.unit() * width_(d);
        const FacetWalk::Query q = walk_.query(x);
        const FacetWalk::Probe p = walk_.probe(q, seed);
        if (p.inside || p.next < 0) continue;
        // A sample the walk cannot place casts no vote: of the paper
        // store's million, 57,304 fail, all but 94 outside the feasible set
        // (an R-tree query each, 6 us near its boundary, had been half of
        // the grid's build).
        const int region = walk_.walk(q, p.next);
        if (region >= 0) cell_votes[c].push_back({p.row, depth_of(p.violation), region});
      }
    }
  });
  return cell_votes;
}

std::map<int, std::int32_t> GridWalkLocator::build_exit_table(const ExplicitMpc& mpc,
                                                              const std::vector<int>& seeds) {
  // votes[seed][(row, depth)][region]: sampled states that leave the seed
  // there, pooled over the cells the seed serves, tallied in cell order.
  const std::vector<std::vector<Vote>> cell_votes = sample_exits(seeds);
  std::map<int, std::map<std::pair<int, int>, std::map<int, int>>> votes;
  for (int c = 0; c < kCells; ++c) {
    for (const Vote& v : cell_votes[c]) ++votes[seeds[c]][{v.row, v.depth}][v.region];
  }
  std::map<int, std::int32_t> first_of_seed;
  for (const auto& [seed, tallies] : votes) {
    const auto first = static_cast<std::int32_t>(facet_first_.size());
    first_of_seed[seed] = first;
    facet_first_.resize(facet_first_.size() + mpc.regions()[seed].H.rows(), -1);
    for (auto it = tallies.begin(); it != tallies.end();) {
      const int row = it->first.first;
      std::vector<std::int32_t> best(kExitDepths, -1);
      for (; it != tallies.end() && it->first.first == row; ++it) {
        const auto& tally = it->second;
        best[it->first.second] =
            std::max_element(tally.begin(), tally.end(), [](const auto& a, const auto& b) {
              return a.second < b.second || (a.second == b.second && a.first > b.first);
            })->first;
      }
      // Depths no sample reached take the nearest sampled depth's region.
      for (int k = 0; k < kExitDepths; ++k) {
        for (int off = 1; best[k] < 0 && off < kExitDepths; ++off) {
          if (k - off >= 0 && best[k - off] >= 0) best[k] = best[k - off];
          if (best[k] < 0 && k + off < kExitDepths && best[k + off] >= 0) best[k] = best[k + off];
        }
      }
      facet_first_[first + row] = static_cast<std::int32_t>(exit_.size());
      exit_.insert(exit_.end(), best.begin(), best.end());
    }
  }
  return first_of_seed;
}

void GridWalkLocator::index_cells(const std::vector<int>& seeds,
                                  const std::map<int, std::int32_t>& first_of_seed) {
  // One entry per distinct seed (its first slot follows from it), so at
  // most one a cell: kCells fits 16 bits.
  static_assert(kCells <= 65536);
  std::map<int, std::uint16_t> entry_of;
  std::vector<int> cells_of_entry;
  cell_entry_.resize(kCells);
  for (int c = 0; c < kCells; ++c) {
    auto [it, fresh] = entry_of.emplace(seeds[c], static_cast<std::uint16_t>(entries_.size()));
    if (fresh) {
      const auto f = first_of_seed.find(seeds[c]);
      entries_.push_back({seeds[c], f != first_of_seed.end() ? f->second : -1});
      cells_of_entry.push_back(0);
    }
    cell_entry_[c] = it->second;
    ++cells_of_entry[it->second];
  }
  if (!entries_.empty())
    hub_ = entries_[std::max_element(cells_of_entry.begin(), cells_of_entry.end()) -
                    cells_of_entry.begin()];
}

int GridWalkLocator::exit_region(const SeedEntry& e, const FacetWalk::Probe& p) const {
  const std::int32_t first = e.first;
  if (first < 0 || p.row < 0) return -1;
  const std::int32_t slot = facet_first_[first + p.row];
  if (slot < 0) return -1;
  return exit_[slot + depth_of(p.violation)];
}

int GridWalkLocator::locate(const StateVector& x, int hint, LocateStats* stats) const {
  // A hint (the previous answer's region) is the walk's best start; if the
  // walk from it fails, the grid starts afresh.
  const FacetWalk::Query q = walk_.query(x);
  if (hint >= 0) {
    const int id = walk_.walk(q, hint, stats);
    if (id >= 0) return id;
  }
  if (stats) ++stats->candidates;
  // The hub is only asked whether it holds x (its test stops at the first
  // row x lies beyond); the exit table's path below reads its most
  // violated row. (Choosing the whole test where no centre lies near x, by
  // the 512-byte grid, saved constrained states the second test but cost
  // every cold state 40 ns at the median: 80 -> 120 ns in the bench.)
  FacetWalk::Probe p = walk_.probe_holds(q, hub_.seed);
  if (p.inside) return hub_.seed;
  // Near a region's centre (the small regions crowd near the corners of
  // X), the walk starts from that region; elsewhere (the thin layers about
  // the hub) from the cell's seed and its exit table, which tell those
  // layers apart better than the distance to a centre does.
  std::uint32_t rows = FacetWalk::kNoRows;
  if (const int near = near_.seed(x, kNearSeed, &rows); near >= 0) {
    prefetch_law(near);
    if (stats) ++stats->walk_steps;
    const int id = walk_.walk(q, near, stats, nullptr, rows);
    if (id >= 0) return id;
  }
  const int cell = cell_of(x);
  const SeedEntry& e = entries_[cell_entry_[cell]];
  if (e.seed != hub_.seed) {
    if (stats) ++stats->candidates;
    p = walk_.probe(q, e.seed);
    if (p.inside) return e.seed;
  } else if (!p.complete) {
    p = walk_.probe(q, hub_.seed);  // the exit table needs its most violated row
  }
  const int exit = exit_region(e, p);
  const int start = exit >= 0 ? exit : p.next;
  if (start >= 0) prefetch_law(start);  // most walks from there end where they start
  int ended = -1;
  if (start >= 0) {
    if (stats) ++stats->walk_steps;
    const int id = walk_.walk(q, start, stats, &ended);
    if (id >= 0) return id;
  }
  // Beyond the feasible set: no region holds x, and the segment walks and
  // the R-tree query would only confirm it (miss states: 16 regions tested,
  // 2.7 us at the median).
  if (beyond_feasible_set(x)) return -1;
  // Along a segment from where the facet walk got to (the shortest way
  // left), then from the cell's centre, unless the first walk left the
  // partition (x beyond the feasible set, most likely: the R-tree decides).
  bool boundary = false;
  int id = line_.walk_from(ended, x, stats, &boundary);
  if (id < 0 && !boundary && centre_held_[cell]) {
    id = line_.walk(corner_of(cell) + 0.5 * width_, e.seed, x, stats);
  }
  if (id >= 0) return id;
  if (stats) stats->fell_back = true;
  return cold_->locate(x, -1, stats);
}

bool GridWalkLocator::beyond_feasible_set(const StateVector& x) const {
  for (Eigen::Index i = 0; i < k_rows_.rows(); ++i) {
    if (k_rows_.row(i).head<kStateDim>().dot(x) - k_rows_(i, kStateDim) > kOutsideMargin)
      return true;
  }
  return false;
}

std::size_t GridWalkLocator::memory_bytes() const {
  return cold_->memory_bytes() + walk_.memory_bytes() + line_.memory_bytes() +
         near_.memory_bytes() + centre_held_.size() +
         (facet_first_.size() + exit_.size()) * sizeof(std::int32_t) +
         cell_entry_.size() * sizeof(std::uint16_t) + entries_.size() * sizeof(SeedEntry) +
         static_cast<std::size_t>(k_rows_.size()) * sizeof(double);
}

}  // namespace

std::unique_ptr<Locator> make_grid_locator(const ExplicitMpc& mpc) {
  return std::make_unique<GridWalkLocator>(mpc);
}

}  // namespace flatmpc::index::internal
