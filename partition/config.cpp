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

namespace {

// A matrix as a list of rows of equal length (a number: 1 x 1; an empty
// list: 0 rows of `cols` columns).
index::Result<Eigen::MatrixXd> matrix_value(const json& v, const std::string& field,
                                            Eigen::Index cols) {
  if (v.is_number()) {
    auto d = Reader::number_value(v, field);
    if (!d) return d.error();
    return Eigen::MatrixXd(Eigen::MatrixXd::Constant(1, 1, d.value()));
  }
  if (!v.is_array()) return bad(field, "must be a matrix (a list of rows)");
  if (v.empty()) return Eigen::MatrixXd(0, cols);
  if (!v[0].is_array()) return bad(field, "must be a matrix (a list of rows)");
  const auto rows = static_cast<Eigen::Index>(v.size());
  const auto n = static_cast<int>(v[0].size());
  if (rows > 4096 || n > 4096) return bad(field, "is too large");
  Eigen::MatrixXd M(rows, n);
  for (Eigen::Index i = 0; i < rows; ++i) {
    const std::string row_field = field + "[" + std::to_string(i) + "]";
    if (!v[i].is_array() || static_cast<int>(v[i].size()) != n)
      return bad(row_field, "must have " + std::to_string(n) + " entries, as the first row");
    auto row = Reader::vector_value(v[i], row_field, n);
    if (!row) return row.error();
    M.row(i) = row.value().transpose();
  }
  return M;
}

index::Result<Eigen::VectorXd> vector_field(const json& parent, const std::string& path,
                                            const std::string& key) {
  if (!parent.contains(key)) return bad(path + key, "missing");
  const json& v = parent.at(key);
  if (!v.is_array()) return bad(path + key, "must be a list of numbers");
  return Reader::vector_value(v, path + key, static_cast<int>(v.size()));
}

index::Result<Eigen::MatrixXd> matrix_field(const json& parent, const std::string& path,
                                            const std::string& key, Eigen::Index cols) {
  if (!parent.contains(key)) return bad(path + key, "missing");
  return matrix_value(parent.at(key), path + key, cols);
}

// A weight: a matrix, or its diagonal as a list of numbers.
index::Result<Eigen::MatrixXd> weight_field(const json& parent, const std::string& path,
                                            const std::string& key) {
  if (!parent.contains(key)) return bad(path + key, "missing");
  const json& v = parent.at(key);
  if (v.is_array() && !v.empty() && v[0].is_number()) {
    auto d = Reader::vector_value(v, path + key, static_cast<int>(v.size()));
    if (!d) return d.error();
    return Eigen::MatrixXd(d.value().asDiagonal());
  }
  return matrix_value(v, path + key, 0);
}

// Fills the fields of `fields` in order, stopping at the first error.
template <class... Fields>
index::Status read_all(Fields&&... fields) {
  index::Status s = index::Ok{};
  ((s.ok() ? (void)(s = fields()) : (void)0), ...);
  return s;
}

index::Result<index::MpqpProblem> parse_mpqp(const json& root) {
  Reader rd;
  auto obj = rd.object(root, "", "mpqp");
  if (!obj) return obj.error();
  const json& j = *obj.value();
  const std::string path = "mpqp.";
  index::MpqpProblem p;
  auto vec = [&](const char* key, Eigen::VectorXd* out) {
    return [&j, &path, key, out]() -> index::Status {
      auto v = vector_field(j, path, key);
      if (!v) return v.error();
      *out = v.value();
      return index::Ok{};
    };
  };
  auto mat = [&](const char* key, Eigen::MatrixXd* out, const Eigen::Index* cols) {
    return [&j, &path, key, out, cols]() -> index::Status {
      auto m = matrix_field(j, path, key, *cols);
      if (!m) return m.error();
      *out = m.value();
      return index::Ok{};
    };
  };
  Eigen::Index n = 0, np = 0;
  if (auto s = read_all(vec("thmin", &p.thmin), vec("thmax", &p.thmax), vec("f", &p.f)); !s)
    return s.error();
  n = p.f.size();
  np = p.thmin.size();
  if (auto s = read_all(mat("H", &p.H, &n), mat("F", &p.F, &np), mat("A", &p.A, &n), vec("b", &p.b),
                        mat("B", &p.B, &np));
      !s)
    return s.error();
  p.Ath.resize(0, np);
  if (j.contains("Ath") || j.contains("bth")) {
    if (auto s = read_all(mat("Ath", &p.Ath, &np), vec("bth", &p.bth)); !s) return s.error();
  }
  if (j.contains("outputs")) {
    auto k = rd.integer(j, path, "outputs");
    if (!k) return k.error();
    if (k.value() < 1) return bad("mpqp.outputs", "must be at least 1");
    p.outputs = k.value();
  }
  if (auto s = index::check(p); !s) return s.error();
  return p;
}

index::Result<index::LtiProblem> parse_lti(const json& root) {
  Reader rd;
  auto obj = rd.object(root, "", "lti");
  if (!obj) return obj.error();
  const json& j = *obj.value();
  const std::string path = "lti.";
  index::LtiProblem p;
  auto A = matrix_field(j, path, "A", 0);
  if (!A) return A.error();
  p.A = A.value();
  auto B = matrix_field(j, path, "B", 0);
  if (!B) return B.error();
  p.B = B.value();
  auto Q = weight_field(j, path, "Q");
  if (!Q) return Q.error();
  p.Q = Q.value();
  auto R = weight_field(j, path, "R");
  if (!R) return R.error();
  p.R = R.value();
  auto N = rd.integer(j, path, "N");
  if (!N) return N.error();
  p.N = N.value();
  for (auto [key, out] : {std::pair{"xmin", &p.xmin}, std::pair{"xmax", &p.xmax},
                          std::pair{"umin", &p.umin}, std::pair{"umax", &p.umax}}) {
    auto v = vector_field(j, path, key);
    if (!v) return v.error();
    *out = v.value();
  }
  if (j.contains("P") && !j.at("P").is_null()) {
    if (j.at("P").is_string()) {
      if (j.at("P").get<std::string>() != "riccati")
        return bad("lti.P", "must be a matrix or \"riccati\"");
      p.riccati = true;
    } else {
      auto P = weight_field(j, path, "P");
      if (!P) return P.error();
      p.P = P.value();
    }
  }
  p.terminal_H.resize(0, p.A.rows());
  if (j.contains("terminal_set") && !j.at("terminal_set").is_null()) {
    const json& t = j.at("terminal_set");
    if (!t.is_object()) return bad("lti.terminal_set", "must be an object {\"H\", \"h\"}");
    auto H = matrix_field(t, "lti.terminal_set.", "H", p.A.rows());
    if (!H) return H.error();
    auto h = vector_field(t, "lti.terminal_set.", "h");
    if (!h) return h.error();
    p.terminal_H = H.value();
    p.terminal_h = h.value();
  }
  if (auto s = index::check(p); !s) return s.error();
  if (p.riccati) {
    if (auto P = index::terminal_weight(p); !P) return P.error();
  }
  return p;
}

index::Result<json> parse_json(const std::string& text) {
  try {
    json root = json::parse(text);
    if (!root.is_object()) return bad("(top level)", "must be an object");
    return root;
  } catch (const json::exception& e) {
    return index::make_error(ErrorCode::kBadConfig, std::string("not valid JSON: ") + e.what());
  }
}

index::Result<std::string> read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return index::make_error(ErrorCode::kIo, path + ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

index::Result<index::Problem> parse_quadcopter(const json& root);

}  // namespace

index::Result<ProblemConfig> parse_problem_config(const std::string& text) {
  auto root = parse_json(text);
  if (!root) return root.error();
  const json& r = root.value();
  ProblemConfig out;
  if (!r.contains("problem")) {
    auto q = parse_quadcopter(r);
    if (!q) return q.error();
    out.quadcopter = std::move(q).value();
    return out;
  }
  const json& kind = r.at("problem");
  const std::string k = kind.is_string() ? kind.get<std::string>() : "";
  out.general.name =
      r.contains("name") && r["name"].is_string() ? r["name"].get<std::string>() : "";
  if (k == "mpqp") {
    auto p = parse_mpqp(r);
    if (!p) return p.error();
    out.kind = out.general.kind = index::ProblemKind::kMpqp;
    out.general.mpqp = std::move(p).value();
  } else if (k == "lti") {
    auto p = parse_lti(r);
    if (!p) return p.error();
    out.kind = out.general.kind = index::ProblemKind::kLti;
    out.general.lti = std::move(p).value();
  } else {
    return bad("problem", "must be \"mpqp\" or \"lti\" (absent: the quadcopter of SPEC section 1)");
  }
  return out;
}

index::Result<ProblemConfig> load_problem_config(const std::string& path) {
  auto text = read_text(path);
  if (!text) return text.error();
  auto r = parse_problem_config(text.value());
  if (!r) return index::make_error(r.error().code, path + ": " + r.error().message);
  return r;
}

index::Result<index::Problem> parse_config(const std::string& text) {
  auto root = parse_json(text);
  if (!root) return root.error();
  if (root.value().contains("problem")) {
    return bad("problem", "this command takes the quadcopter's configuration only");
  }
  return parse_quadcopter(root.value());
}

namespace {

index::Result<index::Problem> parse_quadcopter(const json& root) {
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

}  // namespace

index::Result<index::Problem> load_config(const std::string& path) {
  auto text = read_text(path);
  if (!text) return text.error();
  auto r = parse_config(text.value());
  if (!r) return index::make_error(r.error().code, path + ": " + r.error().message);
  return r;
}

}  // namespace flatmpc::partition
