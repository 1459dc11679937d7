// `import flatmpc`: the facade, the clients, the builder and the simulator
// for Python (SPEC section 10, docs/python.md). Every answer comes from the
// same C++ code as the CLI's: Controller wraps flatmpc::Controller, Client
// the client library, build() the partition builder, simulate() the
// closed loop of `flatmpc sim`.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "flatmpc/client/client.hpp"
#include "flatmpc/client/control_sources.hpp"
#include "flatmpc/client/mission.hpp"
#include "flatmpc/client/simulator.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/checksum_text.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/index/mpqp_problem.hpp"
#include "flatmpc/index/store.hpp"
#include "flatmpc/partition/builder.hpp"
#include "flatmpc/partition/config.hpp"

namespace py = pybind11;
using flatmpc::index::StateVector;

namespace {

// Raised for a state outside the feasible set in strict mode (a ValueError).
struct OutsideFeasibleSet : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// Raised when a server cannot be reached or answers nonsense (a ConnectionError).
struct ServerError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

flatmpc::LookupMode parse_mode(const std::string& mode) {
  if (mode == "strict") return flatmpc::LookupMode::kStrict;
  if (mode == "nearest") return flatmpc::LookupMode::kNearest;
  throw py::value_error("mode must be 'strict' or 'nearest', not '" + mode + "'");
}

// A 6-vector from any sequence of six finite numbers.
StateVector state_from(const py::handle& x, const char* name) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(x);
  if (!a || a.ndim() != 1 || a.shape(0) != 6)
    throw py::value_error(std::string(name) + " must be 6 numbers (x, y, z, vx, vy, vz)");
  StateVector s;
  for (int i = 0; i < 6; ++i) s(i) = a.at(i);
  return s;
}

py::array_t<double> vector_of(const double* data, py::ssize_t n) {
  py::array_t<double> out(n);
  for (py::ssize_t i = 0; i < n; ++i) out.mutable_at(i) = data[i];
  return out;
}

// The answer as Python sees it: flatmpc.Control.
struct PyControl {
  int region = -1;
  std::vector<double> v, sequence;
  double thrust = 0, roll = 0, pitch = 0, cost = 0;
  bool fallback = false;
  static PyControl from(const flatmpc::Control& c) {
    PyControl p;
    p.region = c.region;
    p.v.assign(c.v.data(), c.v.data() + c.v.size());
    p.sequence.assign(c.sequence.data(), c.sequence.data() + c.sequence.size());
    p.thrust = c.u.thrust;
    p.roll = c.u.roll;
    p.pitch = c.u.pitch;
    p.cost = c.cost;
    p.fallback = c.fallback;
    return p;
  }
};

std::string control_repr(const PyControl& c) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "Control(region=%d, v=[%.6g, %.6g, %.6g], thrust=%.6g, roll=%.6g, pitch=%.6g, "
                "cost=%.6g, fallback=%s)",
                c.region, c.v[0], c.v[1], c.v[2], c.thrust, c.roll, c.pitch, c.cost,
                c.fallback ? "True" : "False");
  return buf;
}

// The answer of a problem of kind mpqp or lti: flatmpc.Solution.
struct PySolution {
  int region = -1;
  std::vector<double> z;
  double cost = 0;
};

std::string solution_repr(const PySolution& s) {
  std::string z;
  for (double v : s.z) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%s%.6g", z.empty() ? "" : ", ", v);
    z += buf;
  }
  char buf[96];
  std::snprintf(buf, sizeof buf, "Solution(region=%d, cost=%.6g, z=[", s.region, s.cost);
  return buf + z + "])";
}

// A parameter of n finite numbers from any sequence.
flatmpc::index::ParamVector parameter_from(const py::handle& t, int n) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(t);
  if (!a || a.ndim() != 1 || a.shape(0) != n)
    throw py::value_error("theta must be " + std::to_string(n) +
                          " numbers (the problem's "
                          "parameters)");
  flatmpc::index::ParamVector th(n);
  for (int i = 0; i < n; ++i) th(i) = a.at(i);
  if (!th.allFinite()) throw py::value_error("theta must be finite");
  return th;
}

class PyController {
 public:
  PyController(const std::string& path, const std::string& locator) {
    locator_ = locator;
    if (flatmpc::index::peek_store_kind(path) != flatmpc::index::ProblemKind::kQuadcopter) {
      if (locator != flatmpc::index::kDefaultLocator && locator != "rtree")
        throw py::value_error("an mpqp or lti store is located by its R-tree (locator='rtree')");
      auto s = flatmpc::index::ExplicitSolution::load(path);
      if (!s) throw py::value_error(s.error().message);
      solution_ = std::make_shared<const flatmpc::index::ExplicitSolution>(std::move(s).value());
      locator_ = "rtree";
      return;
    }
    auto c = flatmpc::Controller::open(path, locator);
    if (!c) throw py::value_error(c.error().message);
    ctl_ = std::make_shared<flatmpc::Controller>(std::move(c).value());
  }

  // z*(theta) of an mpqp or lti store; for the quadcopter's, theta is x
  // and the answer evaluate()'s Control.
  py::object solve(const py::handle& theta) const {
    if (!solution_) return py::cast(evaluate(theta, 0.0, "strict", -1));
    const flatmpc::index::ParamVector th = parameter_from(theta, solution_->num_parameters());
    flatmpc::index::SolutionAnswer a;
    flatmpc::EvalStatus st;
    {
      py::gil_scoped_release free;
      st = solution_->solve(th, &a);
    }
    if (st == flatmpc::EvalStatus::kOutsideFeasibleSet)
      throw OutsideFeasibleSet("the parameter is outside the feasible set of the problem");
    if (st != flatmpc::EvalStatus::kOk) throw py::value_error("theta must be finite");
    PySolution out;
    out.region = a.region;
    out.z.assign(a.z.data(), a.z.data() + a.z.size());
    out.cost = a.cost;
    return py::cast(out);
  }

  // Every row of Theta (N, p): {status, region, z (N, k), cost}; for the
  // quadcopter's store evaluate_batch(Theta).
  py::dict solve_batch(const py::handle& Theta) const {
    if (!solution_) return evaluate_batch(Theta, py::float_(0.0), "strict");
    const int p = solution_->num_parameters(), k = solution_->num_outputs();
    const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(Theta);
    if (!a || a.ndim() != 2 || a.shape(1) != p)
      throw py::value_error("Theta must be an array of shape (N, " + std::to_string(p) + ")");
    const py::ssize_t n = a.shape(0);
    py::array_t<int8_t> status(n);
    py::array_t<int32_t> region(n);
    py::array_t<double> z({n, static_cast<py::ssize_t>(k)}), cost(n);
    {
      auto th = a.unchecked<2>();
      auto st = status.mutable_unchecked<1>();
      auto rg = region.mutable_unchecked<1>();
      auto zz = z.mutable_unchecked<2>();
      auto co = cost.mutable_unchecked<1>();
      py::gil_scoped_release free;
      const double nan = std::nan("");
      flatmpc::index::ParamVector t(p);
      flatmpc::index::SolutionAnswer ans;
      for (py::ssize_t i = 0; i < n; ++i) {
        for (int d = 0; d < p; ++d) t(d) = th(i, d);
        const flatmpc::EvalStatus e = solution_->solve(t, &ans);
        const bool ok = e == flatmpc::EvalStatus::kOk;
        st(i) = ok ? 0 : (e == flatmpc::EvalStatus::kInvalidInput ? 2 : 1);
        rg(i) = ok ? ans.region : -1;
        for (int d = 0; d < k; ++d) zz(i, d) = ok ? ans.z(d) : nan;
        co(i) = ok ? ans.cost : nan;
      }
    }
    py::dict out;
    out["status"] = status;
    out["region"] = region;
    out["z"] = z;
    out["cost"] = cost;
    return out;
  }

  PyControl evaluate(const py::handle& x, double psi, const std::string& mode, int hint) const {
    quadcopter_only("evaluate");
    const StateVector s = state_from(x, "x");
    flatmpc::Control out;
    flatmpc::EvalStatus st;
    {
      py::gil_scoped_release free;
      st = ctl_->evaluate(s, psi, &out, parse_mode(mode), hint, flatmpc::Detail::kPlan);
    }
    switch (st) {
      case flatmpc::EvalStatus::kOk:
        return PyControl::from(out);
      case flatmpc::EvalStatus::kOutsideFeasibleSet:
        throw OutsideFeasibleSet("the state is outside the feasible set (strict mode)");
      case flatmpc::EvalStatus::kInvalidInput:
        throw py::value_error("x and psi must be finite");
      case flatmpc::EvalStatus::kFailed:
        break;
    }
    throw std::runtime_error("the evaluation failed");
  }

  py::dict evaluate_batch(const py::handle& X, const py::handle& psi,
                          const std::string& mode_name) const {
    quadcopter_only("evaluate_batch");
    const flatmpc::LookupMode mode = parse_mode(mode_name);
    const py::array raw = py::array::ensure(X);
    if (!raw) throw py::value_error("X must be an array of shape (N, 6)");
    std::string shape = "(";
    for (py::ssize_t d = 0; d < raw.ndim(); ++d)
      shape += (d ? ", " : "") + std::to_string(raw.shape(d));
    shape += raw.ndim() == 1 ? ",)" : ")";
    if (raw.ndim() != 2 || raw.shape(1) != 6)
      throw py::value_error("X must have shape (N, 6), got " + shape);
    const char kind = raw.dtype().kind();
    if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'b')
      throw py::value_error("X must hold numbers, got dtype " +
                            py::str(raw.dtype()).cast<std::string>());
    const auto x = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(raw);
    const py::ssize_t n = x.shape(0);
    std::vector<double> psis;
    if (py::isinstance<py::float_>(psi) || py::isinstance<py::int_>(psi)) {
      psis.assign(static_cast<std::size_t>(n), psi.cast<double>());
    } else {
      const auto p = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(psi);
      if (!p || p.ndim() != 1 || p.shape(0) != n)
        throw py::value_error("psi must be a number or an array of shape (" + std::to_string(n) +
                              ",)");
      psis.assign(p.data(), p.data() + n);
    }
    py::array_t<int8_t> status(n);
    py::array_t<int32_t> region(n);
    py::array_t<double> v({n, static_cast<py::ssize_t>(3)});
    py::array_t<double> thrust(n), roll(n), pitch(n), cost(n);
    py::array_t<bool> fallback(n);
    {
      auto xs = x.unchecked<2>();
      auto st = status.mutable_unchecked<1>();
      auto rg = region.mutable_unchecked<1>();
      auto vv = v.mutable_unchecked<2>();
      auto th = thrust.mutable_unchecked<1>();
      auto ro = roll.mutable_unchecked<1>();
      auto pi = pitch.mutable_unchecked<1>();
      auto co = cost.mutable_unchecked<1>();
      auto fb = fallback.mutable_unchecked<1>();
      py::gil_scoped_release free;
      const double nan = std::nan("");
      int hint = -1;
      flatmpc::Control c;
      for (py::ssize_t i = 0; i < n; ++i) {
        StateVector s;
        for (int d = 0; d < 6; ++d) s(d) = xs(i, d);
        const flatmpc::EvalStatus e = ctl_->evaluate(s, psis[i], &c, mode, hint);
        const bool ok = e == flatmpc::EvalStatus::kOk;
        st(i) = ok ? 0 : (e == flatmpc::EvalStatus::kInvalidInput ? 2 : 1);
        rg(i) = ok ? c.region : -1;
        for (int d = 0; d < 3; ++d) vv(i, d) = ok ? c.v(d) : nan;
        th(i) = ok ? c.u.thrust : nan;
        ro(i) = ok ? c.u.roll : nan;
        pi(i) = ok ? c.u.pitch : nan;
        co(i) = ok ? c.cost : nan;
        fb(i) = ok && c.fallback;
        // Consecutive rows are often neighbours (a trajectory): start there.
        hint = ok ? c.region : -1;
      }
    }
    py::dict out;
    out["status"] = status;
    out["region"] = region;
    out["v"] = v;
    out["thrust"] = thrust;
    out["roll"] = roll;
    out["pitch"] = pitch;
    out["cost"] = cost;
    out["fallback"] = fallback;
    return out;
  }

  std::size_t regions() const {
    return solution_ ? static_cast<std::size_t>(solution_->num_regions()) : ctl_->regions();
  }
  const std::string& locator() const { return locator_; }
  // Precondition: a quadcopter's store (simulate() checks).
  const flatmpc::Controller& controller() const {
    quadcopter_only("simulate");
    return *ctl_;
  }
  std::string kind() const {
    return solution_ ? flatmpc::index::to_string(solution_->problem().kind) : "quadcopter";
  }

 private:
  std::shared_ptr<flatmpc::Controller> ctl_;
  std::string locator_;
  std::shared_ptr<const flatmpc::index::ExplicitSolution> solution_;  // mpqp, lti stores
  void quadcopter_only(const char* what) const {
    if (solution_)
      throw py::value_error(std::string(what) +
                            " answers the quadcopter's stores; this one is of "
                            "kind " +
                            kind() + ": use solve(theta) / solve_batch(Theta)");
  }
};

class PyClient {
 public:
  PyClient(const std::string& url, double timeout, double resend_after) {
    flatmpc::client::ClientOptions o;
    o.timeout_s = timeout;
    o.connect_timeout_s = timeout;
    o.resend_after_s = resend_after;
    if (auto s = o.is_valid(); !s) throw py::value_error(s.error().message);
    auto u = flatmpc::client::parse_server_url(url);
    if (!u) throw py::value_error(u.error().message);
    url_ = u.value();
    client_ = flatmpc::client::make_client(url_, o);
  }

  PyControl evaluate(const py::handle& x, double psi, const std::string& mode, int hint) {
    flatmpc::api::ControlQuery q;
    q.x = state_from(x, "x");
    if (!q.x.allFinite() || !std::isfinite(psi)) throw py::value_error("x and psi must be finite");
    q.psi = psi;
    q.mode = parse_mode(mode);
    if (hint >= 0) q.hint = hint;
    std::optional<flatmpc::index::Result<flatmpc::client::Reply>> r;
    {
      py::gil_scoped_release free;
      r.emplace(client_->control(q));
    }
    if (!*r) throw ServerError(r->error().message);
    if (r->value().status != flatmpc::EvalStatus::kOk)
      throw OutsideFeasibleSet("the state is outside the feasible set (strict mode)");
    return PyControl::from(r->value().control);
  }

  std::string url() const { return url_.text(); }
  flatmpc::client::ControlClient& client() { return *client_; }

 private:
  flatmpc::client::ServerUrl url_;
  std::unique_ptr<flatmpc::client::ControlClient> client_;
};

// The builder of `flatmpc build` for a problem of any kind, without the GIL;
// the summary as a dict.
template <class Problem>
py::dict build_problem(const Problem& problem, const std::string& out, int threads,
                       bool allow_holes) {
  if (threads < 0) throw py::value_error("threads must be >= 0");
  const auto t0 = std::chrono::steady_clock::now();
  flatmpc::partition::ExplorerOptions options;
  options.threads = threads;
  std::optional<flatmpc::index::Result<flatmpc::partition::WrittenStore>> stored;
  {
    py::gil_scoped_release free;
    stored.emplace(flatmpc::partition::build_store(problem, out, options, {}, allow_holes,
                                                   "allow_holes=True"));
  }
  if (!*stored) throw std::runtime_error(stored->error().message);
  const auto& b = stored->value().built;
  const auto& file = stored->value().file;
  py::dict d;
  d["regions"] = b.data.regions.size();
  d["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  d["bytes"] = file.bytes;
  d["checksum"] = flatmpc::index::checksum_text(file.checksum);
  d["certified"] = b.certificate.certified();
  d["facet_points"] = b.certificate.facet_points;
  d["unknown"] = b.certificate.unknown;
  d["path"] = out;
  return d;
}

py::dict build(const std::string& config, const std::string& out, int threads, bool allow_holes) {
  if (threads < 0) throw py::value_error("threads must be >= 0");
  auto problem = flatmpc::partition::load_problem_config(config);
  if (!problem) throw py::value_error(problem.error().message);
  if (problem.value().kind == flatmpc::index::ProblemKind::kQuadcopter)
    return build_problem(problem.value().quadcopter, out, threads, allow_holes);
  return build_problem(problem.value().general, out, threads, allow_holes);
}

// numpy in: a matrix (2-D, or a number for 1 x 1), a vector (1-D, or a
// number for one entry); NaN and infinities are left to check().
Eigen::MatrixXd matrix_from(const py::handle& h, const char* name) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(h);
  if (!a) throw py::value_error(std::string(name) + " must be a matrix of numbers");
  if (a.ndim() == 0) return Eigen::MatrixXd::Constant(1, 1, *a.data());
  if (a.ndim() != 2) throw py::value_error(std::string(name) + " must be a 2-D matrix");
  Eigen::MatrixXd M(a.shape(0), a.shape(1));
  for (py::ssize_t i = 0; i < a.shape(0); ++i)
    for (py::ssize_t j = 0; j < a.shape(1); ++j) M(i, j) = a.at(i, j);
  return M;
}

Eigen::VectorXd vector_from(const py::handle& h, const char* name) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(h);
  if (!a) throw py::value_error(std::string(name) + " must be a vector of numbers");
  if (a.ndim() == 0) return Eigen::VectorXd::Constant(1, *a.data());
  if (a.ndim() != 1) throw py::value_error(std::string(name) + " must be a 1-D vector");
  Eigen::VectorXd v(a.shape(0));
  for (py::ssize_t i = 0; i < a.shape(0); ++i) v(i) = a.at(i);
  return v;
}

// flatmpc.Mpqp and flatmpc.Lti: a problem of SPEC section 13, checked when
// made (ValueError naming the field), built by build(path).
struct PyProblem {
  flatmpc::index::GeneralProblem problem;
  py::dict build(const std::string& out, int threads, bool allow_holes) const {
    return build_problem(problem, out, threads, allow_holes);
  }
};

PyProblem make_mpqp(const py::handle& H, const py::handle& f, const py::handle& F,
                    const py::handle& A, const py::handle& b, const py::handle& B,
                    const py::handle& thmin, const py::handle& thmax, const py::handle& Ath,
                    const py::handle& bth, const py::handle& outputs, const std::string& name) {
  PyProblem p;
  p.problem.kind = flatmpc::index::ProblemKind::kMpqp;
  p.problem.name = name;
  flatmpc::index::MpqpProblem& q = p.problem.mpqp;
  q.H = matrix_from(H, "H");
  q.f = vector_from(f, "f");
  q.F = matrix_from(F, "F");
  q.A = matrix_from(A, "A");
  q.b = vector_from(b, "b");
  q.B = matrix_from(B, "B");
  q.thmin = vector_from(thmin, "thmin");
  q.thmax = vector_from(thmax, "thmax");
  if (Ath.is_none() != bth.is_none()) throw py::value_error("give both Ath and bth, or neither");
  if (Ath.is_none()) {
    q.Ath.resize(0, q.thmin.size());
  } else {
    q.Ath = matrix_from(Ath, "Ath");
    q.bth = vector_from(bth, "bth");
  }
  if (!outputs.is_none()) {
    q.outputs = outputs.cast<int>();
    if (q.outputs < 1) throw py::value_error("mpqp.outputs: must be at least 1");
  }
  if (auto s = flatmpc::index::check(q); !s) throw py::value_error(s.error().message);
  return p;
}

PyProblem make_lti(const py::handle& A, const py::handle& B, const py::handle& Q,
                   const py::handle& R, int N, const py::handle& xmin, const py::handle& xmax,
                   const py::handle& umin, const py::handle& umax, const py::handle& P,
                   const std::string& name) {
  PyProblem p;
  p.problem.kind = flatmpc::index::ProblemKind::kLti;
  p.problem.name = name;
  flatmpc::index::LtiProblem& l = p.problem.lti;
  l.A = matrix_from(A, "A");
  l.B = matrix_from(B, "B");
  l.Q = matrix_from(Q, "Q");
  l.R = matrix_from(R, "R");
  l.N = N;
  l.xmin = vector_from(xmin, "xmin");
  l.xmax = vector_from(xmax, "xmax");
  l.umin = vector_from(umin, "umin");
  l.umax = vector_from(umax, "umax");
  if (py::isinstance<py::str>(P)) {
    if (P.cast<std::string>() != "riccati") throw py::value_error("lti.P: a matrix or 'riccati'");
    l.riccati = true;
  } else if (!P.is_none()) {
    l.P = matrix_from(P, "P");
  }
  l.terminal_H.resize(0, l.A.rows());
  if (auto s = flatmpc::index::check(l); !s) throw py::value_error(s.error().message);
  if (auto w = flatmpc::index::terminal_weight(l); !w) throw py::value_error(w.error().message);
  return p;
}

std::vector<flatmpc::client::Waypoint> waypoints_from(const py::handle& w) {
  std::vector<flatmpc::client::Waypoint> out;
  if (w.is_none()) return out;
  if (py::isinstance<py::str>(w)) {
    auto loaded = flatmpc::client::load_waypoints(w.cast<std::string>());
    if (!loaded) throw py::value_error(loaded.error().message);
    return loaded.value();
  }
  // A list of {"p": [x, y, z], "hold_s": s}: checked as the file format is.
  const py::module_ json = py::module_::import("json");
  py::dict doc;
  doc["waypoints"] = w;
  const std::string text = json.attr("dumps")(doc).cast<std::string>();
  auto parsed = flatmpc::client::parse_waypoints(text);
  if (!parsed) throw py::value_error("waypoints: " + parsed.error().message);
  return parsed.value();
}

// A flight as the CSV's columns of numpy arrays (flatmpc sim's), plus the
// reference and the reach steps of a mission.
py::dict columns(const std::vector<flatmpc::client::SimStep>& run, const std::vector<int>& reached,
                 bool mission) {
  const auto n = static_cast<py::ssize_t>(run.size());
  auto column = [&](auto get) {
    py::array_t<double> a(n);
    auto m = a.mutable_unchecked<1>();
    for (py::ssize_t k = 0; k < n; ++k) m(k) = get(run[static_cast<std::size_t>(k)]);
    return a;
  };
  py::dict d;
  py::array_t<int64_t> step(n);
  py::array_t<int32_t> region(n);
  for (py::ssize_t k = 0; k < n; ++k) {
    step.mutable_at(k) = run[static_cast<std::size_t>(k)].step;
    region.mutable_at(k) = run[static_cast<std::size_t>(k)].control.region;
  }
  d["step"] = step;
  d["t"] = column([](const auto& s) { return s.t; });
  const char* names[] = {"x", "y", "z", "vx", "vy", "vz"};
  for (int i = 0; i < 6; ++i) d[names[i]] = column([i](const auto& s) { return s.x(i); });
  d["psi"] = column([](const auto& s) { return s.psi; });
  d["region"] = region;
  for (int i = 0; i < 3; ++i)
    d[("v" + std::to_string(i + 1)).c_str()] =
        column([i](const auto& s) { return s.control.v(i); });
  d["thrust"] = column([](const auto& s) { return s.control.u.thrust; });
  d["roll"] = column([](const auto& s) { return s.control.u.roll; });
  d["pitch"] = column([](const auto& s) { return s.control.u.pitch; });
  d["lookup_ns"] = column([](const auto& s) { return s.lookup_ns; });
  if (mission) {
    const char* refs[] = {"ref_x", "ref_y", "ref_z"};
    for (int i = 0; i < 3; ++i) d[refs[i]] = column([i](const auto& s) { return s.ref(i); });
    d["reached_step"] =
        py::array_t<int32_t>(static_cast<py::ssize_t>(reached.size()), reached.data());
  }
  return d;
}

py::dict simulate(py::object source, const py::handle& x0, int steps, const py::handle& waypoints,
                  double psi0, double yaw_rate, double disturbance, double noise,
                  unsigned long long seed, const std::string& mode_name, double reach,
                  const std::string& config) {
  const flatmpc::LookupMode mode = parse_mode(mode_name);
  flatmpc::client::SimOptions o;
  o.x0 = state_from(x0, "x0");
  o.steps = steps;
  o.psi0 = psi0;
  o.yaw_rate = yaw_rate;
  o.disturbance_std = disturbance;
  o.noise_std = noise;
  o.seed = seed;
  o.waypoints = waypoints_from(waypoints);
  o.reach = reach;
  if (const flatmpc::index::Status ok = o.is_valid(); !ok)
    throw py::value_error(ok.error().message);

  // The vehicle's model: config= if given, else the Controller's store.
  flatmpc::index::Model model;
  flatmpc::client::ControlSource src;
  if (py::isinstance<PyController>(source)) {
    const PyController& c = source.cast<const PyController&>();
    model = c.controller().mpc().problem().model;
    src = flatmpc::client::embedded_source(c.controller(), mode);
  } else if (py::isinstance<PyClient>(source)) {
    if (config.empty())
      throw py::value_error("simulate with a Client needs config= (the vehicle's model)");
    src = flatmpc::client::remote_source(source.cast<PyClient&>().client(), mode);
  } else {
    throw py::type_error("source must be a flatmpc.Controller or a flatmpc.Client");
  }
  if (!config.empty()) {
    auto p = flatmpc::partition::load_config(config);
    if (!p) throw py::value_error(p.error().message);
    model = p.value().model;
  }
  std::vector<flatmpc::client::SimStep> run;
  std::vector<int> reached;
  flatmpc::index::Status flown = flatmpc::index::Ok{};
  {
    py::gil_scoped_release free;
    flown = flatmpc::client::simulate(model, o, src, &run, &reached);
  }
  if (!flown)
    throw ServerError("step " + std::to_string(run.size()) + ": " + flown.error().message);

  return columns(run, reached, !o.waypoints.empty());
}

}  // namespace

PYBIND11_MODULE(flatmpc, m) {
  m.doc() =
      "flatmpc: the explicit MPC of the flatness-linearised quadcopter (Do and Prodan).\n"
      "Controller(store) evaluates the law; Client(url) asks a flatmpc server; build()\n"
      "makes a store from a configuration; simulate() flies the closed loop.\n"
      "Units are SI: m, m/s, m/s^2, rad (docs/python.md).";
  static py::exception<OutsideFeasibleSet> outside(m, "OutsideFeasibleSet", PyExc_ValueError);
  static py::exception<ServerError> server(m, "ServerError", PyExc_ConnectionError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const OutsideFeasibleSet& e) {
      PyErr_SetString(outside.ptr(), e.what());
    } catch (const ServerError& e) {
      PyErr_SetString(server.ptr(), e.what());
    }
  });

  py::class_<PyControl>(m, "Control", "The answer at a state: region, flat input, attitude, cost.")
      .def_readonly("region", &PyControl::region, "critical region id (-1: solved online)")
      .def_property_readonly(
          "v", [](const PyControl& c) { return vector_of(c.v.data(), 3); },
          "first flat input v (m/s^2), numpy (3,)")
      .def_property_readonly(
          "sequence",
          [](const PyControl& c) {
            return vector_of(c.sequence.data(), static_cast<py::ssize_t>(c.sequence.size()));
          },
          "the whole plan [v_0; ...; v_{Np-1}] (empty over TCP)")
      .def_readonly("thrust", &PyControl::thrust, "m/s^2")
      .def_readonly("roll", &PyControl::roll, "rad")
      .def_readonly("pitch", &PyControl::pitch, "rad")
      .def_readonly("cost", &PyControl::cost, "the MPC objective J*(x)")
      .def_readonly("fallback", &PyControl::fallback, "nearest mode answered outside the set")
      .def("__repr__", &control_repr);

  py::class_<PyController>(m, "Controller",
                           "The explicit law of a region store, evaluated in this process.")
      .def(py::init<const std::string&, const std::string&>(), py::arg("store_path"),
           py::arg("locator") = flatmpc::index::kDefaultLocator,
           "Loads the store (checksum checked) and builds the locator; ValueError if either "
           "fails.")
      .def_property_readonly("regions", &PyController::regions)
      .def_property_readonly("locator", &PyController::locator)
      .def_property_readonly("kind", &PyController::kind)
      .def("solve", &PyController::solve, py::arg("theta"),
           "z*(theta) of an mpqp or lti store as a Solution (region, z, cost); outside the "
           "feasible set raises OutsideFeasibleSet. For the quadcopter's store theta is x and "
           "the answer is evaluate(x)'s Control.")
      .def("solve_batch", &PyController::solve_batch, py::arg("Theta"),
           "Every row of Theta (N, p): a dict of numpy arrays status (int8: 0 ok, 1 outside, "
           "2 invalid), region, z (N, k), cost (NaN where status != 0). Without the GIL.")
      .def("evaluate", &PyController::evaluate, py::arg("x"), py::arg("psi") = 0.0,
           py::arg("mode") = "strict", py::arg("hint") = -1,
           "The control at state x (6 numbers, m and m/s) and yaw psi (rad). Strict mode "
           "outside the feasible set raises OutsideFeasibleSet; nearest mode answers with "
           "fallback=True. Non-finite input raises ValueError.")
      .def("evaluate_batch", &PyController::evaluate_batch, py::arg("X"), py::arg("psi") = 0.0,
           py::arg("mode") = "strict",
           "Every row of X (N, 6); psi a number or (N,). Returns a dict of numpy arrays: status "
           "(int8: 0 ok, 1 outside, 2 invalid), region (int32), v (N, 3), thrust, roll, pitch, "
           "cost (NaN where status != 0), fallback. Runs without the GIL.");

  py::class_<PySolution>(m, "Solution", "The answer of an mpqp or lti store: region, z, cost.")
      .def_readonly("region", &PySolution::region)
      .def_property_readonly("z",
                             [](const PySolution& s) { return vector_of(s.z.data(), s.z.size()); })
      .def_readonly("cost", &PySolution::cost)
      .def("__repr__", &solution_repr);

  py::class_<PyProblem>(m, "Problem", "An mpqp or lti problem (flatmpc.Mpqp, flatmpc.Lti).")
      .def_property_readonly(
          "kind", [](const PyProblem& p) { return flatmpc::index::to_string(p.problem.kind); })
      .def("build", &PyProblem::build, py::arg("path"), py::arg("threads") = 0,
           py::arg("allow_holes") = false,
           "Builds the explicit solution into a store (as `flatmpc build`; coverage "
           "certified); returns the summary dict of flatmpc.build.");
  m.def("Mpqp", &make_mpqp, py::arg("H"), py::arg("f"), py::arg("F"), py::arg("A"), py::arg("b"),
        py::arg("B"), py::arg("thmin"), py::arg("thmax"), py::arg("Ath") = py::none(),
        py::arg("bth") = py::none(), py::arg("outputs") = py::none(), py::arg("name") = "",
        "min 1/2 z'Hz + (f + F th)'z s.t. A z <= b + B th, thmin <= th <= thmax, "
        "Ath th <= bth (pdaqp's convention, numpy in). ValueError naming the field when the "
        "problem is not valid (shapes, finite entries, H positive definite, the limits).");
  m.def("Lti", &make_lti, py::arg("A"), py::arg("B"), py::arg("Q"), py::arg("R"), py::arg("N"),
        py::arg("xmin"), py::arg("xmax"), py::arg("umin"), py::arg("umax"),
        py::arg("P") = py::none(), py::arg("name") = "",
        "A linear MPC in MPT3's conventions (x+ = A x + B u, bounds on x_1..x_N and u, cost "
        "sum x'Qx + u'Ru + x_N'P x_N, P a matrix, 'riccati' or None); parameter x_0, answer u_0.");

  py::class_<PyClient>(m, "Client", "A flatmpc server (the ground station's view).")
      .def(py::init<const std::string&, double, double>(), py::arg("url"), py::arg("timeout") = 2.0,
           py::arg("resend_after") = 0.1,
           "url: 'tcp://host:port' or 'http://host:port'; connects on the first query.")
      .def_property_readonly("url", &PyClient::url)
      .def("evaluate", &PyClient::evaluate, py::arg("x"), py::arg("psi") = 0.0,
           py::arg("mode") = "strict", py::arg("hint") = -1,
           "As Controller.evaluate, answered by the server; ServerError (a ConnectionError) "
           "when it cannot be reached or answers nonsense.");

  m.def("build", &build, py::arg("config_path"), py::arg("out_path"), py::arg("threads") = 0,
        py::arg("allow_holes") = false,
        "Builds the explicit solution of a configuration of any kind (the quadcopter's, "
        "\"mpqp\" or \"lti\") into a store (as `flatmpc build`); returns "
        "{'regions', 'seconds', 'bytes', 'checksum', 'certified', 'facet_points', 'path'}.");
  m.def("simulate", &simulate, py::arg("source"), py::arg("x0"), py::arg("steps") = 400,
        py::arg("waypoints") = py::none(), py::arg("psi0") = 0.0, py::arg("yaw_rate") = 0.0,
        py::arg("disturbance") = 0.0, py::arg("noise") = 0.0, py::arg("seed") = 1,
        py::arg("mode") = "nearest", py::arg("reach") = 0.05, py::arg("config") = "",
        "Flies the closed loop (as `flatmpc sim`) with a Controller or a Client; waypoints: a "
        "mission file's path or a list of {'p': [x, y, z], 'hold_s': s}. Returns the CSV's "
        "columns as numpy arrays (plus ref_x, ref_y, ref_z and reached_step with waypoints).");
  m.def("locator_names", &flatmpc::Controller::locator_names);
}
