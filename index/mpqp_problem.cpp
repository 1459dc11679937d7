#include "flatmpc/index/mpqp_problem.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <vector>

namespace flatmpc::index {
namespace {

Error bad(const std::string& field, const std::string& what) {
  return make_error(ErrorCode::kBadConfig, field + ": " + what);
}

std::string shape(Eigen::Index r, Eigen::Index c) {
  return std::to_string(r) + " x " + std::to_string(c);
}

// The checks every matrix field gets: its shape and finite entries.
Status check_matrix(const Eigen::MatrixXd& M, const std::string& field, Eigen::Index rows,
                    Eigen::Index cols) {
  if (M.rows() != rows || M.cols() != cols) {
    return bad(field, "must be " + shape(rows, cols) + ", is " + shape(M.rows(), M.cols()));
  }
  if (!M.allFinite()) return bad(field, "must hold finite numbers");
  return Ok{};
}

Status check_vector(const Eigen::VectorXd& v, const std::string& field, Eigen::Index n) {
  if (v.size() != n) {
    return bad(field,
               "must have " + std::to_string(n) + " entries, has " + std::to_string(v.size()));
  }
  if (!v.allFinite()) return bad(field, "must hold finite numbers");
  return Ok{};
}

// Symmetric within round-off, then positive definite (Cholesky) or, with
// semi, positive semidefinite (smallest eigenvalue against the largest).
Status check_weight(const Eigen::MatrixXd& W, const std::string& field, bool semi) {
  const double scale = std::max(1.0, W.cwiseAbs().maxCoeff());
  if ((W - W.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) {
    return bad(field, "must be symmetric");
  }
  const Eigen::MatrixXd S = 0.5 * (W + W.transpose());
  if (!semi) {
    const Eigen::LLT<Eigen::MatrixXd> llt(S);
    const Eigen::VectorXd d = S.diagonal();
    bool ok = llt.info() == Eigen::Success;
    if (ok) {  // a pivot at round-off level is not definite
      const Eigen::MatrixXd L = llt.matrixL();
      for (Eigen::Index i = 0; i < S.rows() && ok; ++i) ok = L(i, i) * L(i, i) > 1e-12 * d(i);
    }
    if (!ok) return bad(field, "must be positive definite");
    return Ok{};
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(S);
  if (eig.eigenvalues().minCoeff() < -1e-12 * scale) {
    return bad(field, "must be positive semidefinite");
  }
  return Ok{};
}

Status check_limit(int value, int limit, const std::string& what) {
  if (value < 1) return bad(what, "must be at least 1");
  if (value > limit) {
    return make_error(ErrorCode::kBadConfig, what + ": " + std::to_string(value) +
                                                 " is beyond flatmpc's limit of " +
                                                 std::to_string(limit));
  }
  return Ok{};
}

Status check_box(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, const std::string& lo_name,
                 const std::string& hi_name) {
  for (Eigen::Index i = 0; i < lo.size(); ++i) {
    if (!(lo(i) < hi(i))) {
      return bad(lo_name, "entry " + std::to_string(i) + " must be below " + hi_name +
                              "'s (the box is empty)");
    }
  }
  return Ok{};
}

}  // namespace

const char* to_string(ProblemKind kind) {
  switch (kind) {
    case ProblemKind::kQuadcopter:
      return "quadcopter";
    case ProblemKind::kMpqp:
      return "mpqp";
    case ProblemKind::kLti:
      return "lti";
  }
  return "unknown";
}

Status check(const MpqpProblem& p) {
  const Eigen::Index n = p.H.rows(), np = p.thmin.size(), m = p.A.rows();
  if (auto s = check_limit(static_cast<int>(n), kMaxDecisions, "mpqp.H (variables)"); !s) return s;
  if (auto s = check_limit(static_cast<int>(np), kMaxParameters, "mpqp.thmin (parameters)"); !s)
    return s;
  if (m > kMaxConstraints) {
    return make_error(ErrorCode::kBadConfig, "mpqp.A (rows): " + std::to_string(m) +
                                                 " is beyond flatmpc's limit of " +
                                                 std::to_string(kMaxConstraints));
  }
  if (auto s = check_matrix(p.H, "mpqp.H", n, n); !s) return s;
  if (auto s = check_weight(p.H, "mpqp.H", false); !s) return s;
  if (auto s = check_vector(p.f, "mpqp.f", n); !s) return s;
  if (auto s = check_matrix(p.F, "mpqp.F", n, np); !s) return s;
  if (auto s = check_matrix(p.A, "mpqp.A", m, n); !s) return s;
  if (auto s = check_vector(p.b, "mpqp.b", m); !s) return s;
  if (auto s = check_matrix(p.B, "mpqp.B", m, np); !s) return s;
  if (auto s = check_vector(p.thmin, "mpqp.thmin", np); !s) return s;
  if (auto s = check_vector(p.thmax, "mpqp.thmax", np); !s) return s;
  if (auto s = check_box(p.thmin, p.thmax, "mpqp.thmin", "mpqp.thmax"); !s) return s;
  const Eigen::Index q = p.bth.size();
  if (auto s = check_matrix(p.Ath, "mpqp.Ath", q, np); !s) return s;
  if (auto s = check_vector(p.bth, "mpqp.bth", q); !s) return s;
  for (Eigen::Index i = 0; i < q; ++i) {
    if (p.Ath.row(i).isZero(0.0)) {
      return bad("mpqp.Ath[" + std::to_string(i) + "]", "must not be zero");
    }
  }
  if (p.outputs < 0 || p.outputs > n) {
    return bad("mpqp.outputs", "must be between 1 and the " + std::to_string(n) + " variables");
  }
  return Ok{};
}

Status check(const LtiProblem& p) {
  const Eigen::Index nx = p.A.rows(), nu = p.B.cols();
  if (auto s = check_limit(static_cast<int>(nx), kMaxParameters, "lti.A (states)"); !s) return s;
  if (auto s = check_matrix(p.A, "lti.A", nx, nx); !s) return s;
  if (p.B.rows() != nx) return bad("lti.B", "must have " + std::to_string(nx) + " rows");
  if (auto s = check_limit(static_cast<int>(nu), kMaxDecisions, "lti.B (inputs)"); !s) return s;
  if (auto s = check_matrix(p.B, "lti.B", nx, nu); !s) return s;
  if (p.N < 1) return bad("lti.N", "must be at least 1");
  if (static_cast<long long>(p.N) * nu > kMaxDecisions) {
    return make_error(ErrorCode::kBadConfig, "lti.N: " + std::to_string(p.N) + " steps of " +
                                                 std::to_string(nu) +
                                                 " inputs are beyond flatmpc's limit of " +
                                                 std::to_string(kMaxDecisions) + " variables");
  }
  if (auto s = check_matrix(p.Q, "lti.Q", nx, nx); !s) return s;
  if (auto s = check_weight(p.Q, "lti.Q", true); !s) return s;
  if (auto s = check_matrix(p.R, "lti.R", nu, nu); !s) return s;
  if (auto s = check_weight(p.R, "lti.R", false); !s) return s;
  if (auto s = check_vector(p.xmin, "lti.xmin", nx); !s) return s;
  if (auto s = check_vector(p.xmax, "lti.xmax", nx); !s) return s;
  if (auto s = check_box(p.xmin, p.xmax, "lti.xmin", "lti.xmax"); !s) return s;
  if (auto s = check_vector(p.umin, "lti.umin", nu); !s) return s;
  if (auto s = check_vector(p.umax, "lti.umax", nu); !s) return s;
  if (auto s = check_box(p.umin, p.umax, "lti.umin", "lti.umax"); !s) return s;
  if (p.P.size() > 0) {
    if (auto s = check_matrix(p.P, "lti.P", nx, nx); !s) return s;
    if (auto s = check_weight(p.P, "lti.P", true); !s) return s;
  }
  const Eigen::Index t = p.terminal_h.size();
  if (auto s = check_matrix(p.terminal_H, "lti.terminal_set.H", t, nx); !s) return s;
  if (auto s = check_vector(p.terminal_h, "lti.terminal_set.h", t); !s) return s;
  const long long rows = 2ll * p.N * (nx + nu) + t;
  if (rows > kMaxConstraints) {
    return make_error(ErrorCode::kBadConfig, "lti.N: " + std::to_string(rows) +
                                                 " constraint rows are beyond flatmpc's limit of " +
                                                 std::to_string(kMaxConstraints));
  }
  return Ok{};
}

Result<Eigen::MatrixXd> terminal_weight(const LtiProblem& lti) {
  const Eigen::Index nx = lti.A.rows();
  if (lti.riccati) {
    auto P = solve_dare(lti.A, lti.B, lti.Q, lti.R);
    if (!P) return bad("lti.P", "\"riccati\": " + P.error().message);
    return P.value();
  }
  if (lti.P.size() > 0) return lti.P;
  return Eigen::MatrixXd(Eigen::MatrixXd::Zero(nx, nx));
}

Result<MpqpProblem> mpqp_of(const LtiProblem& lti, Eigen::MatrixXd* Y) {
  auto P = terminal_weight(lti);
  if (!P) return P.error();
  const int nx = static_cast<int>(lti.A.rows()), nu = static_cast<int>(lti.B.cols());
  const int N = lti.N, nz = nu * N;
  // x_k = Phi_k x_0 + Gamma_k z for k = 0..N.
  std::vector<Eigen::MatrixXd> Phi(N + 1), Gamma(N + 1);
  Phi[0] = Eigen::MatrixXd::Identity(nx, nx);
  Gamma[0] = Eigen::MatrixXd::Zero(nx, nz);
  for (int k = 1; k <= N; ++k) {
    Phi[k] = lti.A * Phi[k - 1];
    Gamma[k] = lti.A * Gamma[k - 1];
    Gamma[k].middleCols((k - 1) * nu, nu) += lti.B;
  }
  MpqpProblem out;
  out.H = Eigen::MatrixXd::Zero(nz, nz);
  out.F = Eigen::MatrixXd::Zero(nz, nx);
  out.f = Eigen::VectorXd::Zero(nz);
  Eigen::MatrixXd y = Eigen::MatrixXd::Zero(nx, nx);
  for (int k = 0; k <= N; ++k) {
    const Eigen::MatrixXd& W = k < N ? lti.Q : P.value();
    out.H += 2.0 * Gamma[k].transpose() * W * Gamma[k];
    out.F += 2.0 * Gamma[k].transpose() * W * Phi[k];
    y += Phi[k].transpose() * W * Phi[k];
  }
  for (int k = 0; k < N; ++k) out.H.block(k * nu, k * nu, nu, nu) += 2.0 * lti.R;
  out.H = 0.5 * (out.H + out.H.transpose());
  if (Y) *Y = 0.5 * (y + y.transpose());
  // Rows: u_k <= umax, -u_k <= -umin (k = 0..N-1); then x_k <= xmax,
  // -x_k <= -xmin (k = 1..N); then the terminal set.
  const int t = static_cast<int>(lti.terminal_h.size());
  const int m = 2 * nu * N + 2 * nx * N + t;
  out.A = Eigen::MatrixXd::Zero(m, nz);
  out.b = Eigen::VectorXd::Zero(m);
  out.B = Eigen::MatrixXd::Zero(m, nx);
  int r = 0;
  for (int k = 0; k < N; ++k) {
    for (int i = 0; i < nu; ++i, ++r) {
      out.A(r, k * nu + i) = 1.0;
      out.b(r) = lti.umax(i);
    }
    for (int i = 0; i < nu; ++i, ++r) {
      out.A(r, k * nu + i) = -1.0;
      out.b(r) = -lti.umin(i);
    }
  }
  auto add_state_rows = [&](const Eigen::MatrixXd& Hs, const Eigen::VectorXd& hs, int k) {
    for (Eigen::Index i = 0; i < Hs.rows(); ++i, ++r) {
      out.A.row(r) = Hs.row(i) * Gamma[k];
      out.b(r) = hs(i);
      out.B.row(r) = -Hs.row(i) * Phi[k];
    }
  };
  Eigen::MatrixXd box(2 * nx, nx);
  box << Eigen::MatrixXd::Identity(nx, nx), -Eigen::MatrixXd::Identity(nx, nx);
  Eigen::VectorXd box_h(2 * nx);
  box_h << lti.xmax, -lti.xmin;
  for (int k = 1; k <= N; ++k) add_state_rows(box, box_h, k);
  add_state_rows(lti.terminal_H, lti.terminal_h, N);
  out.thmin = lti.xmin;
  out.thmax = lti.xmax;
  out.Ath.resize(0, nx);
  out.bth.resize(0);
  out.outputs = nu;
  return out;
}

Result<CondensedMpqp> condensed(const MpqpProblem& p, const Eigen::MatrixXd& Y) {
  const int n = p.num_decisions(), np = p.num_parameters();
  CondensedMpqp out;
  out.H = 0.5 * (p.H + p.H.transpose());
  out.f = p.f;
  out.F = p.F;
  out.Y = Y.size() > 0 ? Y : Eigen::MatrixXd(Eigen::MatrixXd::Zero(np, np));
  std::vector<int> rows;
  std::vector<int> domain_rows;  // rows of A that are zero: bounds on th alone
  for (Eigen::Index j = 0; j < p.A.rows(); ++j) {
    if (!p.A.row(j).isZero(0.0)) {
      rows.push_back(static_cast<int>(j));
    } else if (!p.B.row(j).isZero(0.0)) {
      domain_rows.push_back(static_cast<int>(j));
    } else if (p.b(j) < 0) {
      return make_error(ErrorCode::kBadConfig,
                        "mpqp.A[" + std::to_string(j) + "]: the row is zero and b is " +
                            std::to_string(p.b(j)) + " < 0, so no parameter is feasible");
    }
  }
  const int m = static_cast<int>(rows.size());
  out.G.resize(m, n);
  out.w.resize(m);
  out.S.resize(m, np);
  for (int r = 0; r < m; ++r) {
    out.G.row(r) = p.A.row(rows[r]);
    out.w(r) = p.b(rows[r]);
    out.S.row(r) = p.B.row(rows[r]);
  }
  // The domain: the box first, then Ath th <= bth and -B_j th <= b_j, unit rows.
  const Polytope box = box_polytope(p.thmin, p.thmax);
  const Eigen::Index extra = p.Ath.rows() + static_cast<Eigen::Index>(domain_rows.size());
  out.domain.H.resize(box.rows() + extra, np);
  out.domain.h.resize(box.rows() + extra);
  out.domain.H.topRows(box.rows()) = box.H;
  out.domain.h.head(box.rows()) = box.h;
  Eigen::Index r = box.rows();
  auto add = [&](const Eigen::RowVectorXd& a, double rhs) {
    const double norm = a.norm();
    out.domain.H.row(r) = a / norm;
    out.domain.h(r) = rhs / norm;
    ++r;
  };
  for (Eigen::Index i = 0; i < p.Ath.rows(); ++i) add(p.Ath.row(i), p.bth(i));
  for (int j : domain_rows) add(-p.B.row(j), p.b(j));
  return out;
}

Result<CondensedMpqp> condensed(const LtiProblem& lti) {
  Eigen::MatrixXd Y;
  auto p = mpqp_of(lti, &Y);
  if (!p) return p.error();
  return condensed(p.value(), Y);
}

Status check(const GeneralProblem& p) {
  if (p.kind == ProblemKind::kLti) return check(p.lti);
  if (p.kind == ProblemKind::kMpqp) return check(p.mpqp);
  return make_error(ErrorCode::kInvalidArgument, "not a general problem kind");
}

Result<CondensedMpqp> condensed(const GeneralProblem& p) {
  if (auto s = check(p); !s) return s.error();
  if (p.kind == ProblemKind::kLti) return condensed(p.lti);
  return condensed(p.mpqp);
}

}  // namespace flatmpc::index
