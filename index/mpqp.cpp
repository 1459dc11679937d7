#include "flatmpc/index/mpqp.hpp"

namespace flatmpc::index {

double CondensedMpqp::cost(const Eigen::VectorXd& x, const Eigen::VectorXd& z) const {
  const double linear = f.size() == 0 ? 0.0 : f.dot(z);
  return 0.5 * z.dot(H * z) + linear + x.dot(F.transpose() * z) + x.dot(Y * x);
}

CondensedMpqp condense(const Problem& problem) {
  const int Np = problem.mpc.Np;
  const int nx = kStateDim, nv = kInputDim, nz = nv * Np;
  const Eigen::MatrixXd A = state_matrix(problem.model);
  const Eigen::MatrixXd B = input_matrix(problem.model);

  // Prediction x_k = Phi_k x_0 + Gamma_k z for k = 0..Np.
  std::vector<Eigen::MatrixXd> Phi(Np + 1), Gamma(Np + 1);
  Phi[0] = Eigen::MatrixXd::Identity(nx, nx);
  Gamma[0] = Eigen::MatrixXd::Zero(nx, nz);
  for (int k = 1; k <= Np; ++k) {
    Phi[k] = A * Phi[k - 1];
    Gamma[k] = A * Gamma[k - 1];
    Gamma[k].middleCols((k - 1) * nv, nv) += B;
  }

  CondensedMpqp out;
  out.H = Eigen::MatrixXd::Zero(nz, nz);
  out.F = Eigen::MatrixXd::Zero(nz, nx);
  out.Y = Eigen::MatrixXd::Zero(nx, nx);
  for (int k = 0; k <= Np; ++k) {
    const Eigen::MatrixXd Wk =
        (k < Np) ? Eigen::MatrixXd(problem.mpc.Q) : Eigen::MatrixXd(problem.mpc.P);
    out.H += 2.0 * Gamma[k].transpose() * Wk * Gamma[k];
    out.F += 2.0 * Gamma[k].transpose() * Wk * Phi[k];
    out.Y += Phi[k].transpose() * Wk * Phi[k];
  }
  for (int k = 0; k < Np; ++k) {
    out.H.block(k * nv, k * nv, nv, nv) += 2.0 * problem.mpc.R;
  }
  out.H = 0.5 * (out.H + out.H.transpose());
  out.Y = 0.5 * (out.Y + out.Y.transpose());

  const Polytope& Sv = problem.sv.facets;
  const Polytope& X = problem.mpc.X;
  const Polytope& T = problem.mpc.terminal_set;
  const int m = Np * Sv.rows() + Np * X.rows() + T.rows();
  out.G = Eigen::MatrixXd::Zero(m, nz);
  out.w = Eigen::VectorXd::Zero(m);
  out.S = Eigen::MatrixXd::Zero(m, nx);
  out.origin.reserve(m);
  int r = 0;
  for (int k = 0; k < Np; ++k) {
    for (int i = 0; i < Sv.rows(); ++i, ++r) {
      out.G.block(r, k * nv, 1, nv) = Sv.H.row(i);
      out.w(r) = Sv.h(i);
      out.origin.push_back({RowKind::kInput, k, i});
    }
  }
  auto add_state_rows = [&](const Polytope& set, int k, RowKind kind) {
    for (int i = 0; i < set.rows(); ++i, ++r) {
      out.G.row(r) = set.H.row(i) * Gamma[k];
      out.w(r) = set.h(i);
      out.S.row(r) = -set.H.row(i) * Phi[k];
      out.origin.push_back({kind, k, i});
    }
  };
  for (int k = 1; k <= Np; ++k) add_state_rows(X, k, RowKind::kState);
  add_state_rows(T, Np, RowKind::kTerminal);

  out.domain = X;
  return out;
}

CondensedMpqp input_rows_only(const CondensedMpqp& mpqp) {
  std::vector<int> keep;
  for (int i = 0; i < mpqp.num_constraints(); ++i) {
    if (mpqp.origin[i].kind == RowKind::kInput) keep.push_back(i);
  }
  CondensedMpqp out = mpqp;
  const int m = static_cast<int>(keep.size());
  out.G.resize(m, mpqp.num_decisions());
  out.w.resize(m);
  out.S.resize(m, mpqp.num_parameters());
  out.origin.clear();
  for (int r = 0; r < m; ++r) {
    out.G.row(r) = mpqp.G.row(keep[r]);
    out.w(r) = mpqp.w(keep[r]);
    out.S.row(r) = mpqp.S.row(keep[r]);
    out.origin.push_back(mpqp.origin[keep[r]]);
  }
  return out;
}

}  // namespace flatmpc::index
