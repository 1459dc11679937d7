#include "flatmpc/partition/validator.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <sstream>

#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/partition/lp.hpp"

namespace flatmpc::partition {
namespace {

std::string describe(const index::ParamVector& x) {
  std::ostringstream s;
  s.precision(17);
  s << "x = [" << x(0);
  for (Eigen::Index i = 1; i < x.size(); ++i) s << ", " << x(i);
  s << "]";
  return s.str();
}

struct Sampler {
  index::StateVector lo, hi;
  std::mt19937_64 rng;
  index::StateVector uniform() {
    index::StateVector x;
    for (int d = 0; d < index::kStateDim; ++d) {
      x(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
    }
    return x;
  }
};

Sampler make_sampler(const index::Problem& p, unsigned long long seed) {
  Sampler s{index::StateVector::Constant(-1.0), index::StateVector::Constant(1.0),
            std::mt19937_64(seed)};
  Eigen::VectorXd lo, hi;
  p.mpc.X.axis_bounds(&lo, &hi);
  s.lo = lo;
  s.hi = hi;
  return s;
}

// True when x stays feasible with every constraint tightened by margin (in
// units of the row's norm over (z, x)): feasible with room to spare, so a
// missing region there is a real hole, not a question of tolerance at the
// boundary of the feasible set.
class RobustFeasibility {
 public:
  explicit RobustFeasibility(const index::CondensedMpqp& q, double margin) : q_(q) {
    auto s = index::DenseQpSolver::create(q.H, q.G);
    if (s) solver_.emplace(std::move(s).value());
    shrink_.resize(q.num_constraints());
    for (int i = 0; i < q.num_constraints(); ++i) {
      shrink_(i) = margin * std::sqrt(q.G.row(i).squaredNorm() + q.S.row(i).squaredNorm());
    }
  }
  bool operator()(const index::ParamVector& x) {
    if (!solver_) return true;
    const Eigen::VectorXd f = q_.linear_term(x), b = q_.w + q_.S * x - shrink_;
    return solver_->solve(f, b) == index::QpOutcome::kOptimal;
  }

 private:
  const index::CondensedMpqp& q_;
  std::optional<index::DenseQpSolver> solver_;
  Eigen::VectorXd shrink_;
};

// Margin below which a feasible state may lie outside every region (SPEC
// section 2's boundary tolerance, with room for the QP's own tolerances).
constexpr double kBoundaryMargin = 1e-6;
// Two unit half-spaces are one facet seen from both sides when their rows
// and right-hand sides are opposite to within this.
constexpr double kSharedFacetTol = 1e-7;

}  // namespace

namespace {

// Notes a failure: the first one is described.
void note(std::string* first_failure, const std::string& what) {
  if (first_failure->empty()) *first_failure = what;
}

// x moved to within 1e-5 of the feasible set's boundary, on either side, by
// bisection between a feasible and an infeasible state; false (x as it
// was) when no such pair was found.
template <class Feasible>
bool to_boundary(Sampler& sampler, const Feasible& feasible, index::StateVector* x) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  index::StateVector in = index::StateVector::Zero(), out = *x;
  if (feasible(out)) {
    const index::StateVector dir = sampler.uniform().normalized();
    out = *x + 4.0 * dir;
  }
  if (feasible(out) || !feasible(in)) return false;
  for (int it = 0; it < 60 && (out - in).norm() > 1e-5; ++it) {
    const index::StateVector mid = 0.5 * (in + out);
    (feasible(mid) ? in : out) = mid;
  }
  *x = unit(sampler.rng) < 0.5 ? in : out;
  return true;
}

// One sample's verdict: the store's answer (region id, -1 none) against the
// QP's (status qs, plan in qp).
void judge_sample(const index::ExplicitMpc& mpc, RobustFeasibility& robust,
                  const VerifyOptions& options, const index::StateVector& x, index::EvalStatus qs,
                  const index::Control& qp, int id, VerifyReport* rep) {
  if (qs == index::EvalStatus::kFailed) {
    ++rep->mismatches;
    note(&rep->first_failure, "online QP failed at " + describe(x));
    return;
  }
  if (qs != index::EvalStatus::kOk) {
    ++rep->infeasible;
    // Inside only within the boundary tolerance is allowed (SPEC section 2).
    if (id >= 0 && mpc.regions()[id].violation(x) <= 0.0) {
      ++rep->mismatches;
      note(&rep->first_failure,
           "infeasible state strictly inside region " + std::to_string(id) + ": " + describe(x));
    }
    return;
  }
  ++rep->feasible;
  if (id < 0) {
    if (!robust(x)) {
      ++rep->boundary_tolerated;  // feasible by less than the margin
      return;
    }
    ++rep->mismatches;
    note(&rep->first_failure, "feasible state in no region: " + describe(x));
    return;
  }
  index::Control ex;
  mpc.control_in(id, x, 0.0, &ex);
  mpc.plan_in(id, x, &ex.sequence);
  const double err = (ex.sequence - qp.sequence).cwiseAbs().maxCoeff();
  rep->worst_law_error = std::max(rep->worst_law_error, err);
  if (err > options.law_tol) {
    ++rep->mismatches;
    std::ostringstream s;
    s << "law differs from the QP by " << err << " in region " << id << " at " << describe(x);
    note(&rep->first_failure, s.str());
  }
}

}  // namespace

VerifyReport verify_against_qp(const index::ExplicitMpc& mpc, const VerifyOptions& options) {
  VerifyReport rep;
  auto online = index::OnlineMpc::create(mpc.problem());
  if (!online) {
    rep.mismatches = 1;
    rep.first_failure = online.error().message;
    return rep;
  }
  Sampler sampler = make_sampler(mpc.problem(), options.seed);
  RobustFeasibility robust(mpc.mpqp(), kBoundaryMargin);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  index::Control qp;
  auto feasible = [&](const index::StateVector& x) {
    return online.value().evaluate(x, 0.0, index::LookupMode::kStrict, &qp) ==
           index::EvalStatus::kOk;
  };
  const long long report_every = std::max<long long>(1, options.samples / 100);
  for (long long s = 0; s < options.samples; ++s) {
    index::StateVector x = sampler.uniform();
    if (unit(sampler.rng) < options.boundary_share && to_boundary(sampler, feasible, &x))
      ++rep.near_boundary;
    ++rep.samples;
    const index::EvalStatus qs = online.value().evaluate(x, 0.0, index::LookupMode::kStrict, &qp);
    judge_sample(mpc, robust, options, x, qs, qp, mpc.locate_first_hit(x), &rep);
    if (options.progress && (s + 1) % report_every == 0) options.progress(s + 1, options.samples);
  }
  return rep;
}

VerifyReport verify_against_qp(const index::ExplicitSolution& solution,
                               const VerifyOptions& options) {
  VerifyReport rep;
  const index::CondensedMpqp& q = solution.mpqp();
  auto qp = index::DenseQpSolver::create(q.H, q.G);
  if (!qp) {
    rep.mismatches = 1;
    rep.first_failure = qp.error().message;
    return rep;
  }
  const int n = solution.num_parameters();
  Eigen::VectorXd lo, hi;
  q.domain.axis_bounds(&lo, &hi);
  std::mt19937_64 rng(options.seed);
  auto uniform = [&] {
    index::ParamVector x(n);
    for (int d = 0; d < n; ++d) x(d) = std::uniform_real_distribution<double>(lo(d), hi(d))(rng);
    return x;
  };
  auto in_domain = [&](const index::ParamVector& x) { return q.domain.max_violation(x) <= 0.0; };
  auto feasible = [&](const index::ParamVector& x) {
    return in_domain(x) &&
           qp.value().solve(q.linear_term(x), q.w + q.S * x) == index::QpOutcome::kOptimal;
  };
  RobustFeasibility robust(q, kBoundaryMargin);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const long long report_every = std::max<long long>(1, options.samples / 100);
  for (long long s = 0; s < options.samples; ++s) {
    index::ParamVector x = uniform();
    while (!in_domain(x)) x = uniform();
    // Near the feasible set's boundary: bisection towards another sample
    // when exactly one of the two is feasible.
    if (unit(rng) < options.boundary_share) {
      index::ParamVector other = uniform();
      index::ParamVector in = x, out = other;
      const bool fx = feasible(x), fo = feasible(other);
      if (fx != fo) {
        if (!fx) std::swap(in, out);
        for (int it = 0; it < 60 && (out - in).norm() > 1e-5; ++it) {
          const index::ParamVector mid = 0.5 * (in + out);
          (feasible(mid) ? in : out) = mid;
        }
        x = unit(rng) < 0.5 ? in : out;
        ++rep.near_boundary;
      }
    }
    ++rep.samples;
    const index::QpOutcome outcome = qp.value().solve(q.linear_term(x), q.w + q.S * x);
    index::SolutionAnswer answer;
    const index::EvalStatus st = solution.solve(x, &answer);
    if (outcome == index::QpOutcome::kIterationLimit) {
      ++rep.mismatches;
      note(&rep.first_failure, "online QP stopped on its iteration limit at " + describe(x));
    } else if (outcome == index::QpOutcome::kInfeasible) {
      ++rep.infeasible;
      if (st == index::EvalStatus::kOk && solution.region(answer.region).violation(x) <= 0.0) {
        ++rep.mismatches;
        note(&rep.first_failure, "infeasible parameter strictly inside region " +
                                     std::to_string(answer.region) + ": " + describe(x));
      }
    } else {
      ++rep.feasible;
      if (st != index::EvalStatus::kOk) {
        if (!robust(x)) {
          ++rep.boundary_tolerated;
        } else {
          ++rep.mismatches;
          note(&rep.first_failure, "feasible parameter in no region: " + describe(x));
        }
      } else {
        const Eigen::VectorXd z = qp.value().z().head(solution.num_outputs());
        const double err = (answer.z - z).cwiseAbs().maxCoeff();
        rep.worst_law_error = std::max(rep.worst_law_error, err);
        if (err > options.law_tol * std::max(1.0, z.cwiseAbs().maxCoeff())) {
          ++rep.mismatches;
          std::ostringstream m;
          m << "law differs from the QP by " << err << " in region " << answer.region << " at "
            << describe(x);
          note(&rep.first_failure, m.str());
        }
      }
    }
    if (options.progress && (s + 1) % report_every == 0) options.progress(s + 1, options.samples);
  }
  return rep;
}

namespace {

// The region named across each facet of region id must lie on its other
// side: it has the same hyperplane with the normal reversed among its
// facets. (The neighbour lists are symmetric by construction, so symmetry
// alone proves nothing.)
void check_facet_neighbors(const index::ExplicitMpc& mpc, int id, InvariantReport* rep) {
  const auto& regions = mpc.regions();
  const index::Region& r = regions[id];
  for (size_t fi = 0; fi < r.facet_neighbor.size(); ++fi) {
    const int nb = r.facet_neighbor[fi];
    if (nb < 0) continue;
    ++rep->facet_neighbors;
    const index::Region& o = regions[nb];
    const auto f = static_cast<Eigen::Index>(fi);
    bool shared = false;
    for (Eigen::Index k = 0; k < o.H.rows() && !shared; ++k) {
      shared = (o.H.row(k) + r.H.row(f)).cwiseAbs().maxCoeff() <= kSharedFacetTol &&
               std::abs(o.h(k) + r.h(f)) <= kSharedFacetTol;
    }
    if (!shared) {
      ++rep->misplaced_neighbors;
      note(&rep->first_failure, "region " + std::to_string(nb) + ", named across facet " +
                                    std::to_string(r.facets[fi]) + " of region " +
                                    std::to_string(id) + ", does not share that facet");
    }
  }
}

// Region id is not empty, and its law is the QP's at its Chebyshev centre.
void check_region_law(const index::ExplicitMpc& mpc, int id, index::OnlineMpc& online,
                      InvariantReport* rep) {
  const index::Region& r = mpc.regions()[id];
  const ChebyshevBall ball = chebyshev_ball(r.H, r.h, (r.lower + r.upper) / 2, 1e3);
  if (!ball.ok || ball.radius <= 0)
    note(&rep->first_failure, "region " + std::to_string(id) + " is empty");
  rep->min_radius = std::min(rep->min_radius, ball.ok ? ball.radius : -1.0);
  if (!ball.ok) return;
  const index::StateVector c = ball.center;
  index::Control qp, ex;
  if (online.evaluate(c, 0.0, index::LookupMode::kStrict, &qp) != index::EvalStatus::kOk) {
    ++rep->law_mismatches;
  } else {
    mpc.control_in(id, c, 0.0, &ex);
    mpc.plan_in(id, c, &ex.sequence);
    if ((ex.sequence - qp.sequence).cwiseAbs().maxCoeff() > 1e-6) ++rep->law_mismatches;
  }
  if (rep->law_mismatches == 1)
    note(&rep->first_failure,
         "region " + std::to_string(id) + "'s law differs from the QP at its centre");
}

}  // namespace

InvariantReport check_invariants(const index::ExplicitMpc& mpc, long long samples,
                                 unsigned long long seed) {
  InvariantReport rep;
  const auto& regions = mpc.regions();
  rep.regions = static_cast<long long>(regions.size());
  rep.min_radius = INFINITY;
  auto online = index::OnlineMpc::create(mpc.problem());
  if (!online) {
    // Without the QP the law and coverage checks cannot run: that is a
    // failure to report, not checks to skip in silence.
    rep.first_failure = "the online QP cannot be set up: " + online.error().message;
    rep.setup_failed = true;
    return rep;
  }
  for (int id = 0; id < static_cast<int>(regions.size()); ++id) {
    check_region_law(mpc, id, online.value(), &rep);
    check_facet_neighbors(mpc, id, &rep);
  }
  Sampler sampler = make_sampler(mpc.problem(), seed);
  index::Control qp;
  for (long long s = 0; s < samples; ++s) {
    const index::StateVector x = sampler.uniform();
    int strictly = 0, loosely = 0;
    for (const index::Region& r : regions) {
      const double v = r.violation(x);
      strictly += v < -index::kBoundaryTolerance;
      loosely += v <= index::kBoundaryTolerance;
    }
    if (strictly > 1) {
      ++rep.overlaps;
      note(&rep.first_failure, "two regions overlap at " + describe(x));
    }
    if (loosely == 0 && online.value().evaluate(x, 0.0, index::LookupMode::kStrict, &qp) ==
                            index::EvalStatus::kOk) {
      ++rep.uncovered;
      note(&rep.first_failure, "feasible state uncovered: " + describe(x));
    }
  }
  return rep;
}

}  // namespace flatmpc::partition
