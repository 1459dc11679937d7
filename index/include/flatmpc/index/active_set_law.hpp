// The affine pieces of the condensed mpQP for a fixed active set A: the plan
// z(x), the multipliers, the cost J(x), and the candidate half-spaces of the
// critical region {x : lambda_A(x) >= 0, slack_j(x) >= 0 (j not in A), x in X}.
//
// Both the builder (to explore regions) and the store loader (to rebuild each
// region from its active set and facet ids) call the same code, so a loaded
// region equals the built one bit for bit.
//
// Candidate row ids: id < m is constraint row id of G (its multiplier when id
// is in A, its slack otherwise); id >= m is row id - m of the domain X.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <vector>

#include "flatmpc/index/mpqp.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::index {

using RowMatrix6 = Eigen::Matrix<double, Eigen::Dynamic, kStateDim, Eigen::RowMajor>;

struct ActiveSetLaw {
  std::vector<int> active;  // sorted rows of G, linearly independent
  Eigen::MatrixXd Fz;       // z(x) = Fz x + fz, nz x nx
  Eigen::VectorXd fz;
  // J(x) = x' gamma x + alpha' x + beta, the problem's cost on the region.
  Eigen::MatrixXd gamma;
  Eigen::VectorXd alpha;
  double beta = 0.0;
  // Candidate half-spaces rows.row(id) x <= rhs(id), unit-normalised, or with
  // constant(id) set when the row does not depend on x (then rows.row(id) is
  // zero and the row holds iff rhs(id) >= 0).
  RowMatrixX rows;
  Eigen::VectorXd rhs;
  std::vector<char> constant;
  // Per candidate row: the size of the terms summed to form rhs(id) (same
  // normalisation). Round-off in rhs is a small multiple of eps times this,
  // so a constant row is decided relative to it (a multiplier of 2e4 and a
  // round-off of 1e-10 in a tied one are the same scale).
  Eigen::VectorXd rhs_scale;
  // (M_A M_A')^{-1}, k x k: the multipliers' response to right-hand sides.
  Eigen::MatrixXd w_inv;
};

// Hash of a sorted active set (FNV-1a over its rows), for hashed sets and
// maps of active sets.
struct ActiveSetHash {
  size_t operator()(std::span<const int> a) const {
    size_t h = 1469598103934665603ull;
    for (int v : a) h = (h ^ static_cast<size_t>(v)) * 1099511628211ull;
    return h;
  }
};

class MpqpMaps {
 public:
  static Result<MpqpMaps> create(const CondensedMpqp& mpqp);

  int num_constraints() const { return m_; }
  int num_parameters() const { return nx_; }
  int num_candidate_rows() const { return m_ + static_cast<int>(domain_h_.size()); }
  const CondensedMpqp& mpqp() const { return mpqp_; }

  // The law of A (sorted, no duplicates). nullopt when A's rows are linearly
  // dependent or an id is out of range.
  std::optional<ActiveSetLaw> law(std::span<const int> active) const;
  // law() with only the candidate rows in rows_wanted (all when nullopt)
  // computed, bit for bit as law() gives them; the others are left zero
  // and not constant. A store's load wants a region's facets only (12 of
  // the paper's 72 candidate rows).
  std::optional<ActiveSetLaw> law(std::span<const int> active,
                                  std::optional<std::span<const int>> rows_wanted) const;
  // law() up to the plan: active, w_inv, Fz and fz equal law()'s bit for
  // bit; the cost and candidate rows are left empty (a whole plan on
  // demand: 3 us, a sixth of law()).
  std::optional<ActiveSetLaw> plan_law(std::span<const int> active) const;

  // Coefficients a of row j (not in A) on A's rows: M_j = sum_i a_i M_{A_i}
  // in the least-squares sense; exact when j depends on A.
  Eigen::VectorXd dependency(const ActiveSetLaw& law, int j) const;
  // True when row j (not in A) is linearly dependent on A's rows, by the
  // same pivot test as law().
  bool depends_on(const ActiveSetLaw& law, int j) const;

  // Sign of a constant row under the lexicographic perturbation
  // w_l -> w_l + eps^(l+1) of the constraint right-hand sides: true when the
  // row's slack is lexicographically positive, i.e. the region survives the
  // perturbation. It decides between active sets that tie in degenerate
  // problems (LICQ failure, identically weakly active rows), so that the
  // accepted regions have disjoint interiors.
  bool lex_positive(const ActiveSetLaw& law, int id) const;

 private:
  using MatL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
  // The multipliers' map in extended precision, for a set whose round-off
  // growth sent its plan there: [Lam lam0] (k x (nx + 1)) and M_A (k x n).
  struct ExtendedMultipliers {
    MatL lam;
    MatL m_active;
  };
  // plan_law(), also giving the multipliers' map lambda_A(x) = Lam x + lam0
  // and w_A, which law() goes on with, and, when the plan was solved in
  // extended precision and ext is given, that map too.
  std::optional<ActiveSetLaw> solve_plan(std::span<const int> active, Eigen::MatrixXd* Lam,
                                         Eigen::VectorXd* lam0, Eigen::VectorXd* wA,
                                         std::optional<ExtendedMultipliers>* ext = nullptr) const;
  // Candidate row j (pos: its place in A, or -1) as the half-space
  // a x <= b, before normalisation, formed from the extended multipliers.
  void extended_row(const ExtendedMultipliers& ext, int j, int pos, ParamRow* a, double* b) const;
  // Per constraint row: whether it is among rows (all when nullopt).
  std::vector<char> wanted_rows(std::optional<std::span<const int>> rows) const;
  void add_cost(ActiveSetLaw* law) const;         // gamma, alpha, beta from the plan
  void add_domain_rows(ActiveSetLaw* law) const;  // the candidate rows of X (ids >= m)
  CondensedMpqp mpqp_;
  int m_ = 0, n_ = 0, nx_ = 0;
  Eigen::MatrixXd M_, W_, D_, K_, r_inv_;
  // The least-distance problem's constant right-hand side w + G H^{-1} f and
  // the plan's offset H^{-1} f (z = R^{-1} u - K x - k0); w and 0 when f = 0.
  Eigen::VectorXd w_, k0_;
  // R^{-1}, M, R^{-T} F, K and k0 in long double, for the plan (solve_plan).
  Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic> r_inv_l_, m_l_, rtf_l_, K_l_;
  Eigen::Matrix<long double, Eigen::Dynamic, 1> k0_l_;
  Eigen::MatrixXd ext_all_;  // [G S]', one column per constraint row
  Eigen::VectorXd ext_norm_;
  RowMatrixX domain_H_;
  Eigen::VectorXd domain_h_;
  double zero_tol_ = 0.0;
  double m_scale_ = 1.0;  // |R^{-1}|_max |M|_max: the plan's size per unit multiplier
};

}  // namespace flatmpc::index
