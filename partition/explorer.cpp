#include "flatmpc/partition/explorer.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <random>
#include <unordered_set>

#include "flatmpc/index/control.hpp"
#include "flatmpc/index/parallel.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/region_points.hpp"
#include "flatmpc/partition/lp.hpp"

namespace flatmpc::partition {
namespace {

constexpr double kRadiusCap = 1e3;        // bounds the Chebyshev LP; regions are far smaller
constexpr double kDependencyZero = 1e-9;  // relative size of a zero dependency coefficient
// A row moved out by this (unit rows) lies far beyond the parameter box.
constexpr double kFarOut = 1e3;
// A row this close to the plan (per unit of its norm) is tight there; a looser
// figure only queues more sets, which evaluate() turns down.
constexpr double kTightSlack = 1e-8;

std::vector<int> with(const std::vector<int>& a, int add, int drop) {
  std::vector<int> out;
  out.reserve(a.size() + 1);
  for (int v : a) {
    if (v != drop) out.push_back(v);
  }
  if (add >= 0) out.insert(std::upper_bound(out.begin(), out.end(), add), add);
  return out;
}

// The active sets one move across row id away: drop it when active, add it
// when independent, else swap it for each row it depends on.
void add_moves(const index::MpqpMaps& maps, const index::ActiveSetLaw& law,
               const std::vector<int>& active, int id, std::vector<std::vector<int>>* out) {
  if (std::binary_search(active.begin(), active.end(), id)) {
    out->push_back(with(active, -1, id));
  } else if (!maps.depends_on(law, id)) {
    out->push_back(with(active, id, -1));
  } else {
    const Eigen::VectorXd a = maps.dependency(law, id);
    const double scale = a.size() ? a.cwiseAbs().maxCoeff() : 0.0;
    for (Eigen::Index l = 0; l < a.size(); ++l) {
      if (std::abs(a(l)) > kDependencyZero * scale) out->push_back(with(active, id, active[l]));
    }
  }
}

struct Evaluation {
  std::optional<BuiltRegion> region;
  std::vector<std::vector<int>> candidates;
  long long lps = 0;
  bool lp_failed = false;   // the candidate was dropped because an LP failed
  long long undecided = 0;  // LPs answered conservatively (row kept, box widened)
};

// The bounding box of {A_rows x <= b_rows} by 2n LPs from an interior
// point, widened by each LP's gap bound so that it contains the set; an
// axis whose LP fails keeps the outer bound given in lo/hi. Returns the
// number of LPs that failed.
// The LPs are certified with the outer box as enclosure.
long long bounding_box(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                       const std::vector<int>& rows, const Eigen::VectorXd& interior,
                       Eigen::VectorXd* lo, Eigen::VectorXd* hi, long long* lps) {
  const int k = static_cast<int>(rows.size());
  Eigen::MatrixXd As(k, A.cols());
  Eigen::VectorXd bs(k);
  for (int l = 0; l < k; ++l) {
    As.row(l) = A.row(rows[l]);
    bs(l) = b(rows[l]);
  }
  long long failed = 0;
  auto lp = LpSolver::create(As);
  if (lp) lp.value().set_enclosure(*lo, *hi);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(A.cols());
  for (Eigen::Index d = 0; d < A.cols(); ++d) {
    for (const double sign : {1.0, -1.0}) {
      c.setZero();
      c(d) = sign;
      ++*lps;
      const bool solved = lp && lp.value().minimize(c, bs, interior) == LpOutcome::kOptimal;
      failed += !solved;
      if (solved) (sign > 0 ? *lo : *hi)(d) = lp.value().y()(d) - sign * lp.value().gap();
    }
  }
  return failed;
}

// Step 1 of mark_facets: the rows met first by rays from the interior point
// along the axes and the diagonals of pairs of axes (first_hit(dir) gives
// the row, or -1), marked in facet and listed in the order found.
template <typename FirstHit>
std::vector<int> facets_met_by_rays(Eigen::Index n, const FirstHit& first_hit,
                                    std::vector<char>* facet) {
  std::vector<int> known;
  auto add = [&](int j) {
    if (j >= 0 && !(*facet)[j]) {
      (*facet)[j] = 1;
      known.push_back(j);
    }
  };
  Eigen::VectorXd dir(n);
  for (Eigen::Index d = 0; d < n; ++d) {
    for (const double s : {1.0, -1.0}) {
      dir.setZero();
      dir(d) = s;
      add(first_hit(dir));
      for (Eigen::Index e = d + 1; e < n; ++e) {
        for (const double t : {1.0, -1.0}) {
          dir(e) = t;
          add(first_hit(dir));
        }
        dir(e) = 0.0;
      }
    }
  }
  return known;
}

// Clarkson's redundancy removal: marks the rows of {A x <= b} that are
// facets, given a strictly interior point, and gives the set's bounding box.
//  1. Rays from the interior point (along the axes and the diagonals of
//     pairs of axes) find most facets for the price of a product each: the
//     row a ray meets first bounds the set.
//  2. The bounding box of the facets found so far (with the parameter box)
//     contains the region, so a row that no corner of that box violates is
//     redundant without an LP: this settles most rows (the parameter box's
//     own rows only when strictly inside, as they may bound that box).
//  3. Each row left is tested by an LP over the facets known so far; when
//     the row moves that LP's optimum outside, a ray from the interior point
//     to the optimum hits a new facet first.
// The rows listed in bounding (the parameter box) are in every LP, facets or
// not: the set they bound contains the region, so the test stays exact, and
// the LPs stay bounded and small (without them an LP's optimum lay 50 away,
// where the proximal steps crawl). The box of step 2 is the region's box
// when step 3 finds no new facet; else it is computed again.
void mark_facets(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                 const std::vector<int>& bounding, const Eigen::VectorXd& interior, double tol,
                 std::vector<char>* facet, Eigen::VectorXd* lo, Eigen::VectorXd* hi, long long* lps,
                 long long* undecided) {
  const int r = static_cast<int>(A.rows());
  const Eigen::Index n = A.cols();
  const Eigen::VectorXd slack = b - A * interior;
  Eigen::VectorXd rate(r);
  auto first_hit = [&](const Eigen::VectorXd& dir) {
    for (int j = 0; j < r; ++j) rate(j) = A.row(j).dot(dir);
    return index::first_row_hit(rate, slack);
  };
  std::vector<int> known = facets_met_by_rays(n, first_hit, facet);
  auto add = [&](int j) {
    if (j >= 0 && !(*facet)[j]) {
      (*facet)[j] = 1;
      known.push_back(j);
    }
  };
  auto lp_rows = [&](int skip) {
    std::vector<int> rows = known;
    for (int j : bounding) {
      if (!(*facet)[j] && j != skip) rows.push_back(j);
    }
    return rows;
  };
  const Eigen::VectorXd outer_lo = *lo, outer_hi = *hi;
  *undecided += bounding_box(A, b, lp_rows(-1), interior, lo, hi, lps);
  const size_t known_at_box = known.size();
  const Eigen::VectorXd mid = 0.5 * (*lo + *hi), half = 0.5 * (*hi - *lo);
  std::vector<char> in_box_lps(r, 0);
  for (int j : bounding) in_box_lps[j] = 1;
  auto lp = LpSolver::create(A);
  // Row i moved out by 1 (a unit row) may widen the set by as much.
  if (lp) lp.value().set_enclosure(outer_lo.array() - 1.0, outer_hi.array() + 1.0);
  for (int i = 0; i < r; ++i) {
    if ((*facet)[i]) continue;
    // The row's largest value over the box. A row the box's LPs held may
    // bound the box itself, so it is redundant only when strictly below: a
    // row never tight in a convex set is redundant there.
    const double top = A.row(i).dot(mid) + A.row(i).cwiseAbs().dot(half);
    if (in_box_lps[i] ? top < b(i) - tol : top <= b(i) + tol) continue;
    while (!(*facet)[i]) {
      // The LP over the known facets, the bounding rows and row i moved out
      // by 1: one solver over all rows serves every such LP, the rows left
      // out moved far beyond the parameter box.
      Eigen::VectorXd bs = b.array() + kFarOut;
      for (int j : lp_rows(i)) bs(j) = b(j);
      bs(i) = b(i) + 1.0;
      ++*lps;
      if (!lp || lp.value().minimize(-A.row(i).transpose(), bs, interior) != LpOutcome::kOptimal) {
        // Undecided: keeping the row is safe (the region is the same; only
        // its list of half-spaces is longer than needed).
        add(i);
        ++*undecided;
        break;
      }
      // The row's largest value is at most -value + gap.
      if (-lp.value().value() + lp.value().gap() <= b(i) + tol) break;  // redundant
      const int hit = first_hit(lp.value().y() - interior);
      if (hit < 0 || (*facet)[hit]) {
        add(i);  // round-off: the ray found nothing new, so i itself bounds
      } else {
        add(hit);
      }
    }
  }
  if (known.size() == known_at_box) return;
  // New facets: the box of all of them (the bounding rows are facets or redundant).
  *lo = outer_lo;
  *hi = outer_hi;
  std::vector<int> facets;
  for (int i = 0; i < r; ++i) {
    if ((*facet)[i]) facets.push_back(i);
  }
  *undecided += bounding_box(A, b, facets, interior, lo, hi, lps);
}

// ties: kLexicographic breaks ties of constant rows by the lexicographic
// rule; kKeep keeps the set whatever its tied rows say (for a set whose
// region the rule handed to sets that none of them accepted).
enum class Ties { kLexicographic, kKeep };

Evaluation evaluate(const index::MpqpMaps& maps, const std::vector<int>& active,
                    const ExplorerOptions& opt, Ties ties = Ties::kLexicographic) {
  Evaluation ev;
  const auto law = maps.law(active);
  if (!law) return ev;
  const int total = maps.num_candidate_rows();
  std::vector<int> ids;
  ids.reserve(total);
  for (int id = 0; id < total; ++id) {
    if (law->constant[id]) {
      // Round-off in a constant row grows with the terms that formed it.
      const double tie = opt.constant_tol + opt.constant_rel_tol * law->rhs_scale(id);
      if (law->rhs(id) < -tie) return ev;  // empty
      if (ties == Ties::kLexicographic && law->rhs(id) <= tie && !maps.lex_positive(*law, id)) {
        // A tie lost to the lexicographic rule: the region belongs to the
        // active set that differs by this row, so try that one instead.
        add_moves(maps, *law, active, id, &ev.candidates);
        return ev;
      }
      continue;
    }
    ids.push_back(id);
  }
  const int r = static_cast<int>(ids.size());
  Eigen::MatrixXd A(r, maps.num_parameters());
  Eigen::VectorXd b(r);
  for (int i = 0; i < r; ++i) {
    A.row(i) = law->rows.row(ids[i]);
    b(i) = law->rhs(ids[i]);
  }
  // The parameter box holds every region: it certifies the LPs (LpSolver)
  // and is the outer bound of an axis whose LP fails.
  Eigen::VectorXd lo, hi;
  maps.mpqp().domain.axis_bounds(&lo, &hi);
  const ChebyshevBall ball =
      chebyshev_ball(A, b, Eigen::VectorXd::Zero(maps.num_parameters()), kRadiusCap, &lo, &hi);
  ++ev.lps;
  if (!ball.ok) {
    ev.lp_failed = true;
    return ev;
  }
  if (ball.radius < opt.min_radius) return ev;

  BuiltRegion reg;
  reg.active = active;
  reg.center = ball.center;
  reg.radius = ball.radius;
  std::vector<char> alive(r, 0);
  std::vector<int> box_rows;
  for (int i = 0; i < r; ++i) {
    if (ids[i] >= maps.num_constraints()) box_rows.push_back(i);
  }
  mark_facets(A, b, box_rows, ball.center, opt.redundancy_tol, &alive, &lo, &hi, &ev.lps,
              &ev.undecided);
  reg.lower = lo;
  reg.upper = hi;
  const int m = maps.num_constraints();
  for (int i = 0; i < r; ++i) {
    if (!alive[i]) continue;
    const int id = ids[i];
    reg.facets.push_back(id);
    if (id >= m) continue;  // the parameter box: no neighbour
    add_moves(maps, *law, active, id, &ev.candidates);
  }
  ev.region = std::move(reg);
  return ev;
}

}  // namespace

index::Status ExplorerOptions::is_valid() const {
  using index::ErrorCode;
  if (threads < 0) return index::make_error(ErrorCode::kInvalidArgument, "threads must be >= 0");
  if (!(min_radius > 0))
    return index::make_error(ErrorCode::kInvalidArgument, "min_radius must be > 0");
  if (!(redundancy_tol >= 0))
    return index::make_error(ErrorCode::kInvalidArgument, "redundancy_tol must be >= 0");
  if (!(constant_tol >= 0))
    return index::make_error(ErrorCode::kInvalidArgument, "constant_tol must be >= 0");
  if (!(constant_rel_tol >= 0 && constant_rel_tol < 1e-3))
    return index::make_error(ErrorCode::kInvalidArgument, "constant_rel_tol must be in [0, 1e-3)");
  if (random_seeds < 0)
    return index::make_error(ErrorCode::kInvalidArgument, "random_seeds must be >= 0");
  if (max_regions < 1)
    return index::make_error(ErrorCode::kInvalidArgument, "max_regions must be >= 1");
  return index::Ok{};
}

std::optional<BuiltRegion> build_region(const index::MpqpMaps& maps, const std::vector<int>& active,
                                        const ExplorerOptions& options, long long* lps) {
  Evaluation ev = evaluate(maps, active, options);
  if (lps) *lps += ev.lps;
  return std::move(ev.region);
}

index::Result<Explorer> Explorer::create(const index::MpqpMaps& maps,
                                         const ExplorerOptions& options) {
  if (auto s = options.is_valid(); !s) return s.error();
  const index::CondensedMpqp& q = maps.mpqp();
  auto solver = index::DenseQpSolver::create(q.H, q.G);
  if (!solver) return solver.error();
  Explorer ex(maps, options, std::move(solver).value());
  ex.threads_ = index::resolve_threads(options.threads);
  return ex;
}

Explorer::Explorer(const index::MpqpMaps& maps, const ExplorerOptions& options,
                   index::DenseQpSolver solver)
    : maps_(&maps),
      options_(options),
      solver_(std::move(solver)),
      t0_(std::chrono::steady_clock::now()) {}

std::optional<std::vector<int>> Explorer::optimal_active_set(const index::ParamVector& x) {
  const index::CondensedMpqp& q = maps_->mpqp();
  const Eigen::VectorXd f = q.linear_term(x), b = q.w + q.S * x;
  if (solver_.solve(f, b) != index::QpOutcome::kOptimal) return std::nullopt;
  return solver_.active_set();
}

bool Explorer::seed_at(const index::ParamVector& x) {
  auto a = optimal_active_set(x);
  if (!a || !visited_.insert(*a).second) return false;
  frontier_.push_back(std::move(*a));
  return true;
}

bool Explorer::adopt_region_at(const index::ParamVector& x) {
  const auto found = optimal_active_set(x);
  if (!found) return false;
  const auto variants = tight_variants(x, *found);  // while the solver holds x's plan
  if (adopt(*found, x)) return true;
  for (const std::vector<int>& a : variants) {
    if (visited_.count(a) && adopt(a, x)) return true;
  }
  return false;
}

bool Explorer::adopt(const std::vector<int>& a, const index::ParamVector& x) {
  if (accepted_.count(a)) return false;  // accepted already: x is a question of tolerance
  if (std::find(frontier_.begin(), frontier_.end(), a) != frontier_.end()) return false;
  Evaluation ev = evaluate(*maps_, a, options_, Ties::kKeep);
  result_.stats.lps += ev.lps;
  if (!ev.region) return false;
  // Only a region that holds x with room to spare is adopted.
  const auto law = maps_->law(a);
  double worst = -INFINITY;
  for (int id : ev.region->facets) worst = std::max(worst, law->rows.row(id).dot(x) - law->rhs(id));
  if (!(worst < -index::kBoundaryTolerance)) return false;
  visited_.insert(a);
  accepted_.insert(a);
  result_.regions.push_back(std::move(*ev.region));
  ++result_.stats.adopted;
  for (auto& c : ev.candidates) {
    if (visited_.insert(c).second) frontier_.push_back(std::move(c));
  }
  return true;
}

std::vector<std::vector<int>> Explorer::tight_variants(const index::ParamVector& x,
                                                       const std::vector<int>& working) const {
  const index::CondensedMpqp& q = maps_->mpqp();
  const Eigen::VectorXd slack = q.w + q.S * x - q.G * solver_.z();
  std::vector<std::vector<int>> out;
  for (int t = 0; t < static_cast<int>(q.G.rows()); ++t) {
    if (std::binary_search(working.begin(), working.end(), t)) continue;
    if (!(slack(t) <= kTightSlack * std::max(1.0, q.G.row(t).norm()))) continue;
    std::vector<int> set = working;
    set.push_back(t);
    std::sort(set.begin(), set.end());
    out.push_back(set);
    for (size_t k = 0; k < working.size(); ++k) {
      set = working;
      set[k] = t;
      std::sort(set.begin(), set.end());
      out.push_back(set);
    }
  }
  return out;
}

int Explorer::seed_tight_sets_at(const index::ParamVector& x) {
  const auto working = optimal_active_set(x);
  if (!working) return 0;
  int queued = 0;
  for (std::vector<int>& set : tight_variants(x, *working)) {
    if (!visited_.insert(set).second) continue;
    frontier_.push_back(std::move(set));
    ++queued;
  }
  return queued;
}

index::Status Explorer::run_round() {
  std::vector<Evaluation> evals(frontier_.size());
  std::atomic<size_t> next{0}, done_in_round{0}, accepted_in_round{0};
  // A round of a long horizon holds 10^5 candidates and takes minutes: the
  // calling thread reports progress within it about once a second (the
  // callback is only ever called from this thread).
  auto last_report = std::chrono::steady_clock::now();
  auto work = [&](bool reporting) {
    for (size_t i; (i = next.fetch_add(1)) < frontier_.size();) {
      evals[i] = evaluate(*maps_, frontier_[i], options_);
      if (evals[i].region) ++accepted_in_round;
      ++done_in_round;
      const auto now = std::chrono::steady_clock::now();
      if (reporting && options_.progress && now - last_report > std::chrono::seconds(1)) {
        last_report = now;
        ExploreProgress p = progress();
        p.regions += static_cast<long long>(accepted_in_round.load());
        p.candidates += static_cast<long long>(done_in_round.load());
        p.open = static_cast<long long>(frontier_.size() - done_in_round.load());
        options_.progress(p);
      }
    }
  };
  index::run_on_threads(static_cast<int>(std::min<size_t>(threads_, frontier_.size())), work);

  result_.stats.candidates += static_cast<long long>(frontier_.size());
  std::vector<std::vector<int>> upcoming;
  for (Evaluation& ev : evals) {
    result_.stats.lps += ev.lps;
    result_.stats.lp_failures += ev.lp_failed;
    result_.stats.undecided_lps += ev.undecided;
    if (ev.region) {
      accepted_.insert(ev.region->active);
      result_.regions.push_back(std::move(*ev.region));
    }
    for (auto& c : ev.candidates) {
      if (visited_.insert(c).second) upcoming.push_back(std::move(c));
    }
  }
  frontier_ = std::move(upcoming);
  if (static_cast<long long>(result_.regions.size()) > options_.max_regions) {
    return index::make_error(index::ErrorCode::kUnsupported,
                             "more than " + std::to_string(options_.max_regions) +
                                 " regions; raise max_regions or simplify the problem");
  }
  if (options_.progress) options_.progress(progress());
  return index::Ok{};
}

index::Status Explorer::run() {
  while (!frontier_.empty()) {
    if (auto s = run_round(); !s) return s;
  }
  return index::Ok{};
}

index::Status Explorer::run_with_random_seeds() {
  const index::CondensedMpqp& q = maps_->mpqp();
  std::mt19937_64 rng(options_.seed);
  Eigen::VectorXd lo, hi;
  q.domain.axis_bounds(&lo, &hi);
  int seeds_left = options_.random_seeds;
  while (true) {
    if (auto s = run(); !s) return s;
    while (frontier_.empty() && seeds_left > 0) {
      --seeds_left;
      Eigen::VectorXd x(q.num_parameters());
      for (int d = 0; d < q.num_parameters(); ++d) {
        x(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
      }
      if (q.domain.max_violation(x) <= 0 && seed_at(x)) ++result_.stats.seeds_used;
    }
    if (frontier_.empty()) return index::Ok{};
  }
}

ExploreProgress Explorer::progress() const {
  ExploreProgress p;
  p.regions = static_cast<long long>(result_.regions.size());
  p.candidates = result_.stats.candidates;
  p.open = static_cast<long long>(frontier_.size());
  p.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  return p;
}

ExploreResult Explorer::sorted_result() const {
  ExploreResult out = result_;
  std::sort(out.regions.begin(), out.regions.end(),
            [](const BuiltRegion& a, const BuiltRegion& b) { return a.active < b.active; });
  out.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  return out;
}

index::Status Explorer::run_from_domain() {
  const index::CondensedMpqp& q = maps_->mpqp();
  const ChebyshevBall dom =
      chebyshev_ball(q.domain.H, q.domain.h, Eigen::VectorXd::Zero(q.num_parameters()), kRadiusCap);
  if (dom.ok) seed_at(dom.center);
  return run_with_random_seeds();
}

index::Result<ExploreResult> explore(const index::MpqpMaps& maps, const ExplorerOptions& options) {
  auto ex = Explorer::create(maps, options);
  if (!ex) return ex.error();
  if (auto s = ex.value().run_from_domain(); !s) return s.error();
  return ex.value().sorted_result();
}

}  // namespace flatmpc::partition
