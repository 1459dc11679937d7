#include "flatmpc/partition/coverage.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>

#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/parallel.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/region_points.hpp"
#include "flatmpc/partition/feasible_set.hpp"
#include "flatmpc/partition/lp.hpp"

namespace flatmpc::partition {
namespace {

constexpr double kParallel = 1e-12;  // in-plane norm below which a row is parallel to the facet
constexpr double kRadiusCap = 10.0;  // bounds the facet-centre LP (X is far smaller)

// What one region's facets gave; merged in region order.
struct RegionCoverage {
  long long facets = 0, thin = 0, points = 0, by_neighbor = 0, by_other = 0, boundary = 0,
            uncovered = 0, lp_failures = 0, unknown = 0, by_simplex = 0;
  std::vector<UncoveredPoint> found;
};

// The vectors of a dimension N (the quadcopter's 6, fixed, so that its
// certificate keeps its arithmetic; or Eigen::Dynamic up to kMaxParameters).
template <int N>
struct Dims {
  static constexpr int kMax = N == Eigen::Dynamic ? index::kMaxParameters : N;
  static constexpr int kW = N == Eigen::Dynamic ? Eigen::Dynamic : N - 1;  // a facet's hyperplane
  static constexpr int kMaxW = kMax - 1;
  using Vec = Eigen::Matrix<double, N, 1, Eigen::ColMajor, kMax, 1>;
  using Mat = Eigen::Matrix<double, N, N, Eigen::ColMajor, kMax, kMax>;
  using WVec = Eigen::Matrix<double, kW, 1, Eigen::ColMajor, kMaxW, 1>;
  using WRow = Eigen::Matrix<double, 1, kW, Eigen::RowMajor, 1, kMaxW>;
  using Frame = Eigen::Matrix<double, N, kW, Eigen::ColMajor, kMax, kMaxW>;
};

// Region lookup by the partition's own locator: the R-tree of an
// ExplicitMpc, or an ExplicitSolution's.
struct MpcLocate {
  const index::Locator& locator;
  int operator()(const index::StateVector& x) const { return locator.locate(x); }
};
struct SolutionLocate {
  const index::ExplicitSolution& solution;
  int operator()(const index::ParamVector& x) const { return solution.locate(x); }
};

// One worker's solvers, over a partition P (ExplicitMpc or ExplicitSolution)
// of parameter dimension N.
template <class P, int Dim, class Locate>
class FacetProber {
  using Vec = typename Dims<Dim>::Vec;
  using Mat = typename Dims<Dim>::Mat;
  using WVec = typename Dims<Dim>::WVec;
  using WRow = typename Dims<Dim>::WRow;
  static constexpr int kWFixed = Dims<Dim>::kW;

 public:
  FacetProber(const P& mpc, Locate locate, const CoverageOptions& options, index::DenseQpSolver qp,
              FeasibleSetOracle oracle)
      : mpc_(mpc),
        locate_(locate),
        options_(options),
        qp_(std::move(qp)),
        oracle_(std::move(oracle)),
        n_(mpc.mpqp().num_parameters()),
        kw_(n_ - 1) {}

  RegionCoverage check_region(int id) {
    RegionCoverage out;
    const auto& r = mpc_.region(id);
    const int m = mpc_.mpqp().num_constraints();
    const ChebyshevBall ball =
        chebyshev_ball(r.H, r.h, Vec(r.lower + 0.5 * (r.upper - r.lower)), 1e3);
    const bool centred = ball.ok && ball.radius > 0;
    for (size_t fi = 0; fi < r.facets.size(); ++fi) {
      if (r.facets[fi] >= m) continue;  // the parameter box: nothing lies beyond
      ++out.facets;
      if (!centred || !probe_by_rays(id, static_cast<int>(fi), ball.center, &out)) {
        probe_from_facet_centre(id, static_cast<int>(fi), &out);
      }
    }
    return out;
  }

 private:
  // Points of facet fi where rays from the region's centre c leave through
  // it: along its normal, and tilted (45 degrees) along both signs of a basis
  // of its hyperplane. False, with nothing probed, when the normal ray leaves
  // through another facet (then the facet's own centre is needed).
  bool probe_by_rays(int id, int fi, const Eigen::VectorXd& c, RegionCoverage* out) {
    const auto& r = mpc_.region(id);
    const Vec a = r.H.row(fi).transpose();
    const Eigen::VectorXd slack = r.h - r.H * c;
    auto exit_through = [&](const Vec& dir, Vec* hit) {
      double t = INFINITY;
      const int best = index::first_row_hit(r.H * dir, slack, &t);
      *hit = c + t * dir;
      return best == fi;
    };
    Vec hit;
    if (!exit_through(a, &hit)) return false;
    probe(id, fi, hit, a, out);
    const Eigen::HouseholderQR<Vec> qr(a);
    const Mat Q = qr.householderQ();
    for (int d = 0; d < std::min(options_.directions, kw_); ++d) {
      for (const double sign : {1.0, -1.0}) {
        const Vec dir = a + sign * Q.col(d + 1);
        if (exit_through(dir, &hit)) probe(id, fi, hit, a, out);
      }
    }
    return true;
  }

  // Facet fi of a region in coordinates w of its hyperplane, x = p0 + N w:
  // the other rows become G w <= e, with |G_j| in g_norm (the radius
  // coefficient of the facet's Chebyshev LP).
  struct FacetFrame {
    Vec a;  // the facet's unit normal
    Vec p0;
    typename Dims<Dim>::Frame N;
    Eigen::MatrixXd G;
    Eigen::VectorXd e, g_norm;
  };

  // False when an opposite parallel row closes the facet.
  template <class R>
  bool facet_frame(const R& r, int fi, FacetFrame* f) const {
    const int nf = static_cast<int>(r.H.rows());
    f->a = r.H.row(fi).transpose();
    const Eigen::HouseholderQR<Vec> qr(f->a);
    const Mat Q = qr.householderQ();
    if constexpr (Dim == Eigen::Dynamic) {
      f->N = Q.rightCols(kw_);
    } else {
      f->N = Q.template rightCols<kWFixed>();
    }
    f->p0 = r.h(fi) * f->a;
    f->G.resize(nf, kw_);
    f->e.resize(nf);
    f->g_norm.resize(nf);
    int k = 0;
    for (int j = 0; j < nf; ++j) {
      if (j == fi) continue;
      const WRow g = r.H.row(j) * f->N;
      const double e = r.h(j) - r.H.row(j).dot(f->p0);
      const double gn = g.norm();
      if (gn <= kParallel) {
        if (e < -index::kBoundaryTolerance) return false;
        continue;
      }
      f->G.row(k) = g;
      f->e(k) = e;
      f->g_norm(k) = gn;
      ++k;
    }
    f->G.conservativeResize(k, kw_);
    f->e.conservativeResize(k);
    f->g_norm.conservativeResize(k);
    return true;
  }

  // The radius of the largest ball about w inside the facet, and the slacks there.
  static double facet_radius(const FacetFrame& f, const WVec& w, Eigen::VectorXd* slack) {
    *slack = f.e - f.G * w;
    double radius = INFINITY;
    for (Eigen::Index j = 0; j < slack->size(); ++j)
      radius = std::min(radius, (*slack)(j) / f.g_norm(j));
    return radius;
  }

  // A point well inside the facet: the foot of the region's box centre on
  // the hyperplane when it is inside (cheap), else the facet's Chebyshev
  // centre (an LP). False when that LP fails.
  template <class R>
  bool facet_centre(const R& r, const FacetFrame& f, WVec* w0, Eigen::VectorXd* slack0,
                    double* radius, double min_radius) const {
    const int kW = kw_;
    const Vec centre = r.lower + 0.5 * (r.upper - r.lower);
    *w0 = f.N.transpose() * (centre - f.p0);
    *radius = facet_radius(f, *w0, slack0);
    if (*radius >= min_radius) return true;
    const Eigen::Index k = f.G.rows();
    Eigen::MatrixXd rows(k + 1, kW + 1);
    Eigen::VectorXd rhs(k + 1);
    rows.topLeftCorner(k, kW) = f.G;
    rows.topRightCorner(k, 1) = f.g_norm;
    rows.row(k).setZero();
    rows(k, kW) = 1.0;  // radius <= cap
    rhs.head(k) = f.e;
    rhs(k) = kRadiusCap;
    auto lp = LpSolver::create(rows);
    Eigen::VectorXd c = Eigen::VectorXd::Zero(kW + 1), y0 = Eigen::VectorXd::Zero(kW + 1);
    c(kW) = -1.0;
    y0.head(kW) = *w0;
    if (!lp || lp.value().minimize(c, rhs, y0) != LpOutcome::kOptimal) return false;
    *w0 = lp.value().y().head(kW);
    if (!w0->allFinite()) return false;
    *radius = facet_radius(f, *w0, slack0);
    return true;
  }

  // The facet's centre within its hyperplane, and points part of the way
  // from it towards the facet's edges.
  void probe_from_facet_centre(int id, int fi, RegionCoverage* out) {
    const auto& r = mpc_.region(id);
    FacetFrame f;
    if (!facet_frame(r, fi, &f)) {
      ++out->thin;
      return;
    }
    WVec w0;
    Eigen::VectorXd slack0;
    double radius = 0.0;
    if (!facet_centre(r, f, &w0, &slack0, &radius, options_.min_facet_radius)) {
      ++out->lp_failures;
      return;
    }
    if (!(radius >= options_.min_facet_radius)) {
      ++out->thin;
      return;
    }
    probe(id, fi, f.p0 + f.N * w0, f.a, out);
    for (int d = 0; d < std::min(options_.directions, kw_); ++d) {
      for (const double sign : {1.0, -1.0}) {
        const Eigen::VectorXd rate = sign * f.G.col(d);
        double t = INFINITY;
        for (Eigen::Index j = 0; j < rate.size(); ++j) {
          if (rate(j) > 0) t = std::min(t, slack0(j) / rate(j));
        }
        if (!std::isfinite(t)) continue;
        WVec w = w0;
        w(d) += sign * options_.edge_share * t;
        probe(id, fi, f.p0 + f.N * w, f.a, out);
      }
    }
  }

  // One point of facet fi of region id, moved step_out beyond it.
  void probe(int id, int fi, const Vec& on_facet, const Vec& normal, RegionCoverage* out) {
    const Vec x = on_facet + options_.step_out * normal;
    if (!x.allFinite()) {  // no point to probe: the facet is not certified
      ++out->lp_failures;
      return;
    }
    ++out->points;
    const auto& r = mpc_.region(id);
    const int across = r.facet_neighbor[fi];
    if (across >= 0 && held(across, x)) {
      ++out->by_neighbor;
      return;
    }
    if (mpc_.mpqp().domain.max_violation(x) > index::kBoundaryTolerance) {
      ++out->boundary;  // beyond the parameter box: not part of the domain
      return;
    }
    // Where the move rule names no region across, the facet most likely
    // bounds the feasible set: the QP says so at once. Elsewhere a walk from
    // the region across (or this one) finds the holder in a few steps.
    // Whether the QP is feasible there (with the margin); a solve that
    // stops on its iteration limit shows neither, and the point is counted
    // unknown: a failure of the certificate, never the boundary.
    std::optional<index::QpOutcome> outcome;
    auto feasible = [&] {
      if (!outcome) {
        outcome = oracle_.decide(x);
        out->by_simplex += oracle_.decided_by_simplex();
      }
      return *outcome == index::QpOutcome::kOptimal;
    };
    auto unknown = [&] { return outcome == index::QpOutcome::kIterationLimit; };
    if (across < 0 && !feasible()) {
      ++(unknown() ? out->unknown : out->boundary);
      return;
    }
    // Usually a neighbour of this region or of the one across holds it
    // (boxes overlap in 6-D, so the R-tree tests dozens of candidates).
    for (const int from : {id, across}) {
      if (from < 0) continue;
      for (int nb : mpc_.region(from).neighbors) {
        if (nb != across && nb != id && held(nb, x)) {
          ++out->by_other;
          return;
        }
      }
    }
    if (across >= 0 && !feasible()) {
      ++(unknown() ? out->unknown : out->boundary);
      return;
    }
    const int found = locate_(x);
    if (found >= 0 && found != id) {
      ++out->by_other;
      return;
    }
    ++out->uncovered;
    if (static_cast<int>(out->found.size()) < options_.max_reported) {
      UncoveredPoint u;
      u.x = x;
      u.region = id;
      u.facet = r.facets[fi];
      const index::CondensedMpqp& q = mpc_.mpqp();
      if (qp_.solve(q.linear_term(x), q.w + q.S * x) == index::QpOutcome::kOptimal)
        u.active = qp_.active_set();
      out->found.push_back(std::move(u));
    }
  }

  bool held(int id, const Vec& x) const {
    return mpc_.region(id).violation_upto(x, index::kBoundaryTolerance) <=
           index::kBoundaryTolerance;
  }

  const P& mpc_;
  Locate locate_;
  const CoverageOptions& options_;
  index::DenseQpSolver qp_;  // the active set reported at an uncovered point
  FeasibleSetOracle oracle_;
  int n_, kw_;  // the parameter's dimension and its facets'
};

}  // namespace

index::Status CoverageOptions::is_valid() const {
  using index::ErrorCode;
  if (!(step_out > index::kBoundaryTolerance && step_out < 1e-2))
    return index::make_error(ErrorCode::kInvalidArgument,
                             "step_out must be above the boundary tolerance and below 1e-2");
  if (directions < 0)
    return index::make_error(ErrorCode::kInvalidArgument, "directions must be >= 0");
  if (!(edge_share > 0 && edge_share < 1))
    return index::make_error(ErrorCode::kInvalidArgument, "edge_share must be in (0, 1)");
  if (!(min_facet_radius >= 0))
    return index::make_error(ErrorCode::kInvalidArgument, "min_facet_radius must be >= 0");
  if (!(feasibility.margin >= 0))
    return index::make_error(ErrorCode::kInvalidArgument, "feasibility margin must be >= 0");
  if (threads < 0) return index::make_error(ErrorCode::kInvalidArgument, "threads must be >= 0");
  if (max_reported < 0)
    return index::make_error(ErrorCode::kInvalidArgument, "max_reported must be >= 0");
  return index::Ok{};
}

namespace {

template <int N, class P, class Locate>
index::Result<CoverageReport> certify(const P& mpc, Locate locate, const CoverageOptions& options,
                                      const std::vector<int>& regions) {
  if (auto s = options.is_valid(); !s) return s.error();
  const auto t0 = std::chrono::steady_clock::now();
  const int total = mpc.num_regions();
  std::vector<int> ids = regions;
  if (ids.empty()) {
    ids.resize(total);
    for (int i = 0; i < total; ++i) ids[i] = i;
  }
  for (int id : ids) {
    if (id < 0 || id >= total)
      return index::make_error(index::ErrorCode::kInvalidArgument,
                               "region " + std::to_string(id) + " is not in the store");
  }
  auto qp = index::DenseQpSolver::create(mpc.mpqp().H, mpc.mpqp().G, options.feasibility.qp);
  if (!qp) return qp.error();
  auto oracle = FeasibleSetOracle::create(mpc.mpqp(), options.feasibility);
  if (!oracle) return oracle.error();
  const int threads = std::max(
      1, std::min<int>(index::resolve_threads(options.threads), static_cast<int>(ids.size())));

  std::vector<RegionCoverage> per(ids.size());
  std::atomic<size_t> next{0}, done{0};
  auto last_report = std::chrono::steady_clock::now();
  auto work = [&](bool reporting) {
    FacetProber<P, N, Locate> prober(mpc, locate, options, qp.value(), oracle.value());
    for (size_t i; (i = next.fetch_add(1)) < ids.size();) {
      per[i] = prober.check_region(ids[i]);
      ++done;
      const auto now = std::chrono::steady_clock::now();
      if (reporting && options.progress && now - last_report > std::chrono::seconds(1)) {
        last_report = now;
        options.progress(static_cast<long long>(done.load()), static_cast<long long>(ids.size()));
      }
    }
  };
  index::run_on_threads(threads, work);

  CoverageReport rep;
  rep.regions = static_cast<long long>(ids.size());
  for (RegionCoverage& c : per) {
    rep.facets += c.facets;
    rep.thin_facets += c.thin;
    rep.facet_points += c.points;
    rep.by_neighbor += c.by_neighbor;
    rep.by_other += c.by_other;
    rep.boundary += c.boundary;
    rep.uncovered += c.uncovered;
    rep.lp_failures += c.lp_failures;
    rep.unknown += c.unknown;
    rep.decided_by_simplex += c.by_simplex;
    for (UncoveredPoint& u : c.found) {
      if (static_cast<int>(rep.uncovered_points.size()) < options.max_reported)
        rep.uncovered_points.push_back(std::move(u));
    }
  }
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace

index::Result<CoverageReport> certify_coverage(const index::ExplicitMpc& mpc,
                                               const CoverageOptions& options,
                                               const std::vector<int>& regions) {
  const auto rtree = index::make_locator("rtree", mpc);
  return certify<index::kStateDim>(mpc, MpcLocate{*rtree}, options, regions);
}

index::Result<CoverageReport> certify_coverage(const index::ExplicitSolution& solution,
                                               const CoverageOptions& options,
                                               const std::vector<int>& regions) {
  return certify<Eigen::Dynamic>(solution, SolutionLocate{solution}, options, regions);
}

}  // namespace flatmpc::partition
