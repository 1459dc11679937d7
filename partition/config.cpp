#include "flatmpc/partition/config.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "flatmpc/partition/flat_input_set.hpp"

namespace flatmpc::partition {
namespace {

using index::Error;
using index::ErrorCode;
using nlohmann::json;

Error bad(const std::string& field, const std::string& what) {
  return index::make_error(ErrorCode::kBadConfig, field + ": " + what);
}

// Reads a required or optional field of an object; each getter reports the
// dotted path of the field it failed on.
class Reader {
 public:
  index::Result<const json*> object(const json& parent, const std::string& path,
                                    const std::string& key) const {
    if (!parent.contains(key)) return bad(path + key, "missing");
    const json& v = parent.at(key);
    if (!v.is_object()) return bad(path + key, "must be an object");
    return &v;
  }

  index::Result<double> number(const json& parent, const std::string& path,
                               const std::string& key) const {
    if (!parent.contains(key)) return bad(path + key, "missing");
    return number_value(parent.at(key), path + key);
  }

  static index::Result<double> number_value(const json& v, const std::string& field) {
    if (!v.is_number()) return bad(field, "must be a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) return bad(field, "must be finite");
    return d;
  }

  index::Result<int> integer(const json& parent, const std::string& path,
                             const std::string& key) const {
    if (!parent.contains(key)) return bad(path + key, "missing");
    const json& v = parent.at(key);
    if (!v.is_number_integer()) return bad(path + key, "must be an integer");
    const auto i = v.get<long long>();
    if (i < -1000000 || i > 1000000) return bad(path + key, "out of range");
    return static_cast<int>(i);
  }

  static index::Result<Eigen::VectorXd> vector_value(const json& v, const std::string& field,
                                                     int n) {
    if (!v.is_array()) return bad(field, "must be an array of " + std::to_string(n) + " numbers");
    if (static_cast<int>(v.size()) != n) {
      return bad(field,
                 "must have " + std::to_string(n) + " entries, has " + std::to_string(v.size()));
    }
    Eigen::VectorXd out(n);
    for (int i = 0; i < n; ++i) {
      auto d = number_value(v[i], field + "[" + std::to_string(i) + "]");
      if (!d) return d.error();
      out(i) = d.value();
    }
    return out;
  }

  // A weight matrix given as its diagonal (n numbers) or in full (n x n).
  static index::Result<Eigen::MatrixXd> weight(const json& parent, const std::string& path,
                                               const std::string& key, int n) {
    const std::string field = path + key;
    if (!parent.contains(key)) return bad(field, "missing");
    const json& v = parent.at(key);
    Eigen::MatrixXd W;
    if (v.is_array() && !v.empty() && v[0].is_array()) {
      if (static_cast<int>(v.size()) != n)
        return bad(field, "must have " + std::to_string(n) + " rows");
      W.resize(n, n);
      for (int i = 0; i < n; ++i) {
        auto row = vector_value(v[i], field + "[" + std::to_string(i) + "]", n);
        if (!row) return row.error();
        W.row(i) = row.value().transpose();
      }
    } else {
      auto diag = vector_value(v, field, n);
      if (!diag) return diag.error();
      W = diag.value().asDiagonal();
    }
    if ((W - W.transpose()).cwiseAbs().maxCoeff() >
        1e-12 * std::max(1.0, W.cwiseAbs().maxCoeff())) {
      return bad(field, "must be symmetric");
    }
    Eigen::LLT<Eigen::MatrixXd> llt(W);
    if (llt.info() != Eigen::Success) return bad(field, "must be positive definite");
    return W;
  }

  // A box {"lower": [...], "upper": [...]} or a polytope {"H": [[..]..], "h": [..]}.
  static index::Result<index::Polytope> polytope(const json& v, const std::string& field,
                                                 bool allow_general) {
    if (!v.is_object()) return bad(field, "must be an object");
    const int n = index::kStateDim;
    if (v.contains("lower") || v.contains("upper")) {
      if (!v.contains("lower")) return bad(field + ".lower", "missing");
      if (!v.contains("upper")) return bad(field + ".upper", "missing");
      auto lo = vector_value(v.at("lower"), field + ".lower", n);
      if (!lo) return lo.error();
      auto hi = vector_value(v.at("upper"), field + ".upper", n);
      if (!hi) return hi.error();
      for (int i = 0; i < n; ++i) {
        if (!(lo.value()(i) < hi.value()(i))) {
          return bad(field, "lower[" + std::to_string(i) + "] must be below upper[" +
                                std::to_string(i) + "]");
        }
      }
      return index::box_polytope(lo.value(), hi.value());
    }
    if (!allow_general) return bad(field, "must be a box {\"lower\": [6], \"upper\": [6]}");
    if (!v.contains("H")) return bad(field + ".H", "missing");
    if (!v.contains("h")) return bad(field + ".h", "missing");
    const json& H = v.at("H");
    if (!H.is_array() || H.empty()) return bad(field + ".H", "must be a non-empty array of rows");
    const int m = static_cast<int>(H.size());
    auto h = vector_value(v.at("h"), field + ".h", m);
    if (!h) return h.error();
    index::Polytope p;
    p.H.resize(m, n);
    p.h = h.value();
    for (int i = 0; i < m; ++i) {
      auto row = vector_value(H[i], field + ".H[" + std::to_string(i) + "]", n);
      if (!row) return row.error();
      const double norm = row.value().norm();
      if (norm == 0.0) return bad(field + ".H[" + std::to_string(i) + "]", "must not be zero");
      p.H.row(i) = row.value().transpose() / norm;  // unit rows (SPEC section 2)
      p.h(i) /= norm;
    }
    return p;
  }
};

}  // namespace

namespace {

// "model": Ts, g, Tmax, eps_max, checked.
index::Result<index::Model> parse_model(Reader& rd, const json& root) {
  auto model = rd.object(root, "", "model");
  if (!model) return model.error();
  const json& jm = *model.value();
  auto Ts = rd.number(jm, "model.", "Ts");
  if (!Ts) return Ts.error();
  auto g = rd.number(jm, "model.", "g");
  if (!g) return g.error();
  auto Tmax = rd.number(jm, "model.", "Tmax");
  if (!Tmax) return Tmax.error();
  auto eps = rd.number(jm, "model.", "eps_max");
  if (!eps) return eps.error();
  if (!(Ts.value() > 0)) return bad("model.Ts", "must be positive");
  if (!(g.value() > 0)) return bad("model.g", "must be positive");
  if (!(Tmax.value() > g.value()))
    return bad("model.Tmax", "must exceed model.g (the drone must be able to hover)");
  // Beyond this the input set's hull loses all precision (1e300 crashed the
  // CGAL hull with SIGFPE); 100 g is far beyond any quadcopter.
  if (!(g.value() <= 1e3 && Tmax.value() <= 100.0 * g.value()))
    return bad("model.Tmax", "must be at most 100 model.g (and model.g at most 1e3)");
  if (!(eps.value() > 0 && eps.value() < std::numbers::pi / 2))
    return bad("model.eps_max", "must be in (0, pi/2)");
  return index::Model{Ts.value(), g.value(), Tmax.value(), eps.value()};
}

// "mpc.terminal_cost" ("none" or "riccati", P solved for the model) and
// "mpc.terminal_set" (a polytope, or none) into p.mpc.
index::Status parse_terminal(const json& jc, index::Problem* p) {
  const std::string tc = jc.contains("terminal_cost") && jc["terminal_cost"].is_string()
                             ? jc["terminal_cost"].get<std::string>()
                             : (jc.contains("terminal_cost") ? "?" : "none");
  if (tc == "none") {
    p->mpc.terminal_cost = index::TerminalCost::kNone;
  } else if (tc == "riccati") {
    p->mpc.terminal_cost = index::TerminalCost::kRiccati;
    auto P = index::solve_dare(index::state_matrix(p->model), index::input_matrix(p->model),
                               p->mpc.Q, p->mpc.R);
    if (!P) return P.error();
    p->mpc.P = P.value();
  } else {
    return bad("mpc.terminal_cost", "must be \"none\" or \"riccati\"");
  }
  p->mpc.terminal_set.H.resize(0, index::kStateDim);
  p->mpc.terminal_set.h.resize(0);
  if (jc.contains("terminal_set") && !jc.at("terminal_set").is_null()) {
    auto T = Reader::polytope(jc.at("terminal_set"), "mpc.terminal_set", /*allow_general=*/true);
    if (!T) return T.error();
    p->mpc.terminal_set = T.value();
  }
  return index::Ok{};
}

// "mpc": Np, Q, R, X and the terminal ingredients into p->mpc (the model
// already read: a Riccati terminal cost needs it).
index::Status parse_mpc(Reader& rd, const json& root, index::Problem* p) {
  auto mpc = rd.object(root, "", "mpc");
  if (!mpc) return mpc.error();
  const json& jc = *mpc.value();
  auto Np = rd.integer(jc, "mpc.", "Np");
  if (!Np) return Np.error();
  if (Np.value() < 1 || Np.value() > 20) return bad("mpc.Np", "must be in 1..20");
  p->mpc.Np = Np.value();
  auto Q = Reader::weight(jc, "mpc.", "Q", index::kStateDim);
  if (!Q) return Q.error();
  p->mpc.Q = Q.value();
  auto R = Reader::weight(jc, "mpc.", "R", index::kInputDim);
  if (!R) return R.error();
  p->mpc.R = R.value();
  if (!jc.contains("X")) return bad("mpc.X", "missing");
  auto X = Reader::polytope(jc.at("X"), "mpc.X", /*allow_general=*/false);
  if (!X) return X.error();
  p->mpc.X = X.value();
  return parse_terminal(jc, p);
}

}  // namespace

index::Result<index::Problem> parse_config(const std::string& text) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {
    return index::make_error(ErrorCode::kBadConfig, std::string("not valid JSON: ") + e.what());
  }
  if (!root.is_object()) return bad("(top level)", "must be an object");
  Reader rd;
  index::Problem p;
  p.name = root.contains("name") && root["name"].is_string() ? root["name"].get<std::string>() : "";
  auto model = parse_model(rd, root);
  if (!model) return model.error();
  p.model = model.value();
  // S_v's sizes are read (and reported) before the MPC's fields, as always.
  auto sv = rd.object(root, "", "flat_input_set");
  if (!sv) return sv.error();
  auto s1 = rd.integer(*sv.value(), "flat_input_set.", "s1");
  if (!s1) return s1.error();
  auto s2 = rd.integer(*sv.value(), "flat_input_set.", "s2");
  if (!s2) return s2.error();
  if (const index::Status s = parse_mpc(rd, root, &p); !s) return s.error();
  auto set = build_flat_input_set(p.model, s1.value(), s2.value());
  if (!set) return set.error();
  p.sv = std::move(set).value();
  return p;
}

index::Result<index::Problem> load_config(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return index::make_error(ErrorCode::kIo, path + ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  auto r = parse_config(ss.str());
  if (!r) return index::make_error(r.error().code, path + ": " + r.error().message);
  return r;
}

}  // namespace flatmpc::partition
