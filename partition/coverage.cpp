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

// One worker's solvers.
class FacetProber {
 public:
  FacetProber(const index::ExplicitMpc& mpc, const index::Locator& locator,
              const CoverageOptions& options, index::DenseQpSolver qp, FeasibleSetOracle oracle)
      : mpc_(mpc),
        locator_(locator),
        options_(options),
        qp_(std::move(qp)),
        oracle_(std::move(oracle)) {}

  RegionCoverage check_region(int id) {
    RegionCoverage out;
    const index::Region& r = mpc_.regions()[id];
    const int m = mpc_.mpqp().num_constraints();
    const ChebyshevBall ball =
        chebyshev_ball(r.H, r.h, index::StateVector(r.lower + 0.5 * (r.upper - r.lower)), 1e3);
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
    const index::Region& r = mpc_.regions()[id];
    const Eigen::Matrix<double, index::kStateDim, 1> a = r.H.row(fi).transpose();
    const Eigen::VectorXd slack = r.h - r.H * c;
    auto exit_through = [&](const index::StateVector& dir, index::StateVector* hit) {
      double t = INFINITY;
      const int best = index::first_row_hit(r.H * dir, slack, &t);
      *hit = c + t * dir;
      return best == fi;
    };
    index::StateVector hit;
    if (!exit_through(a, &hit)) return false;
    probe(id, fi, hit, a, out);
    const Eigen::HouseholderQR<Eigen::Matrix<double, index::kStateDim, 1>> qr(a);
    const Eigen::Matrix<double, index::kStateDim, index::kStateDim> Q = qr.householderQ();
    for (int d = 0; d < std::min(options_.directions, index::kStateDim - 1); ++d) {
      for (const double sign : {1.0, -1.0}) {
        const index::StateVector dir = a + sign * Q.col(d + 1);
        if (exit_through(dir, &hit)) probe(id, fi, hit, a, out);
      }
    }
    return true;
  }

  static constexpr int kW = index::kStateDim - 1;  // dimension of a facet's hyperplane

  // Facet fi of a region in coordinates w of its hyperplane, x = p0 + N w:
  // the other rows become G w <= e, with |G_j| in g_norm (the radius
  // coefficient of the facet's Chebyshev LP).
  struct FacetFrame {
    Eigen::Matrix<double, index::kStateDim, 1> a;  // the facet's unit normal
    index::StateVector p0;
    Eigen::Matrix<double, index::kStateDim, kW> N;
    Eigen::MatrixXd G;
    Eigen::VectorXd e, g_norm;
  };

  // False when an opposite parallel row closes the facet.
  static bool facet_frame(const index::Region& r, int fi, FacetFrame* f) {
    const int nf = static_cast<int>(r.H.rows());
    f->a = r.H.row(fi).transpose();
    const Eigen::HouseholderQR<Eigen::Matrix<double, index::kStateDim, 1>> qr(f->a);
    const Eigen::Matrix<double, index::kStateDim, index::kStateDim> Q = qr.householderQ();
    f->N = Q.rightCols<kW>();
    f->p0 = r.h(fi) * f->a;
    f->G.resize(nf, kW);
    f->e.resize(nf);
    f->g_norm.resize(nf);
    int k = 0;
    for (int j = 0; j < nf; ++j) {
      if (j == fi) continue;
      const Eigen::Matrix<double, 1, kW> g = r.H.row(j) * f->N;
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
    f->G.conservativeResize(k, kW);
    f->e.conservativeResize(k);
    f->g_norm.conservativeResize(k);
    return true;
  }

  // The radius of the largest ball about w inside the facet, and the slacks there.
  static double facet_radius(const FacetFrame& f, const Eigen::Matrix<double, kW, 1>& w,
                             Eigen::VectorXd* slack) {
    *slack = f.e - f.G * w;
    double radius = INFINITY;
    for (Eigen::Index j = 0; j < slack->size(); ++j)
      radius = std::min(radius, (*slack)(j) / f.g_norm(j));
    return radius;
  }

  // A point well inside the facet: the foot of the region's box centre on
  // the hyperplane when it is inside (cheap), else the facet's Chebyshev
  // centre (an LP). False when that LP fails.
  static bool facet_centre(const index::Region& r, const FacetFrame& f,
                           Eigen::Matrix<double, kW, 1>* w0, Eigen::VectorXd* slack0,
                           double* radius, double min_radius) {
    const index::StateVector centre = r.lower + 0.5 * (r.upper - r.lower);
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
    y0.head<kW>() = *w0;
    if (!lp || lp.value().minimize(c, rhs, y0) != LpOutcome::kOptimal) return false;
    *w0 = lp.value().y().head<kW>();
    if (!w0->allFinite()) return false;
    *radius = facet_radius(f, *w0, slack0);
    return true;
  }

  // The facet's centre within its hyperplane, and points part of the way
  // from it towards the facet's edges.
  void probe_from_facet_centre(int id, int fi, RegionCoverage* out) {
    const index::Region& r = mpc_.regions()[id];
    FacetFrame f;
    if (!facet_frame(r, fi, &f)) {
      ++out->thin;
      return;
    }
    Eigen::Matrix<double, kW, 1> w0;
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
    for (int d = 0; d < std::min(options_.directions, kW); ++d) {
      for (const double sign : {1.0, -1.0}) {
        const Eigen::VectorXd rate = sign * f.G.col(d);
        double t = INFINITY;
        for (Eigen::Index j = 0; j < rate.size(); ++j) {
          if (rate(j) > 0) t = std::min(t, slack0(j) / rate(j));
        }
        if (!std::isfinite(t)) continue;
        Eigen::Matrix<double, kW, 1> w = w0;
        w(d) += sign * options_.edge_share * t;
        probe(id, fi, f.p0 + f.N * w, f.a, out);
      }
    }
  }

  // One point of facet fi of region id, moved step_out beyond it.
  void probe(int id, int fi, const index::StateVector& on_facet,
             const Eigen::Matrix<double, index::kStateDim, 1>& normal, RegionCoverage* out) {
    const index::StateVector x = on_facet + options_.step_out * normal;
    if (!x.allFinite()) {  // no point to probe: the facet is not certified
      ++out->lp_failures;
      return;
    }
    ++out->points;
    const index::Region& r = mpc_.regions()[id];
    const int across = r.facet_neighbor[fi];
    if (across >= 0 && held(across, x)) {
      ++out->by_neighbor;
      return;
    }
    if (mpc_.problem().mpc.X.max_violation(x) > index::kBoundaryTolerance) {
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
      for (int nb : mpc_.regions()[from].neighbors) {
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
    const int found = locator_.locate(x);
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

  bool held(int id, const index::StateVector& x) const {
    return mpc_.regions()[id].violation_upto(x, index::kBoundaryTolerance) <=
           index::kBoundaryTolerance;
  }

  const index::ExplicitMpc& mpc_;
  const index::Locator& locator_;
  const CoverageOptions& options_;
  index::DenseQpSolver qp_;  // the active set reported at an uncovered point
  FeasibleSetOracle oracle_;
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

index::Result<CoverageReport> certify_coverage(const index::ExplicitMpc& mpc,
                                               const CoverageOptions& options,
                                               const std::vector<int>& regions) {
  if (auto s = options.is_valid(); !s) return s.error();
  const auto t0 = std::chrono::steady_clock::now();
  const int total = static_cast<int>(mpc.regions().size());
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
  const auto rtree = index::make_locator("rtree", mpc);
  const int threads = std::max(
      1, std::min<int>(index::resolve_threads(options.threads), static_cast<int>(ids.size())));

  std::vector<RegionCoverage> per(ids.size());
  std::atomic<size_t> next{0}, done{0};
  auto last_report = std::chrono::steady_clock::now();
  auto work = [&](bool reporting) {
    FacetProber prober(mpc, *rtree, options, qp.value(), oracle.value());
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

}  // namespace flatmpc::partition
