// The problem kinds of SPEC section 13 besides the quadcopter: a general
// multi-parametric QP in pdaqp's convention, and a linear MPC (LTI model) in
// MPT3's, which is condensed into one. Both become the CondensedMpqp that the
// builder, the store and the locators share.
//
//   mpqp:  min_z 1/2 z'Hz + (f + F th)'z  s.t.  A z <= b + B th,
//          thmin <= th <= thmax,  Ath th <= bth
//   lti:   x_{k+1} = A x_k + B u_k,  x_0 = th,  x_k in [xmin, xmax] (k = 1..N),
//          u_k in [umin, umax],  cost sum_{k<N} x_k'Q x_k + u_k'R u_k (+ x_N'P x_N),
//          terminal set H x_N <= h; z = [u_0; ...; u_{N-1}], the answer u_0.
//
// Matrices are plain data; check() validates one (shapes, finite entries, H
// symmetric positive definite, a non-empty box, the limits of parameter.hpp)
// with one line naming the field, and condensed() is only given checked data.
#pragma once

#include <Eigen/Core>
#include <string>

#include "flatmpc/index/mpqp.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::index {

enum class ProblemKind { kQuadcopter, kMpqp, kLti };
const char* to_string(ProblemKind kind);

struct MpqpProblem {
  Eigen::MatrixXd H;             // n x n, symmetric positive definite
  Eigen::VectorXd f;             // n
  Eigen::MatrixXd F;             // n x p
  Eigen::MatrixXd A;             // m x n
  Eigen::VectorXd b;             // m
  Eigen::MatrixXd B;             // m x p
  Eigen::VectorXd thmin, thmax;  // p, thmin < thmax
  Eigen::MatrixXd Ath;           // q x p (q may be 0)
  Eigen::VectorXd bth;           // q
  int outputs = 0;               // entries of z in the answer; 0: all n

  int num_parameters() const { return static_cast<int>(thmin.size()); }
  int num_decisions() const { return static_cast<int>(H.rows()); }
  int num_outputs() const { return outputs > 0 ? outputs : num_decisions(); }
};

struct LtiProblem {
  Eigen::MatrixXd A;  // nx x nx
  Eigen::MatrixXd B;  // nx x nu
  Eigen::MatrixXd Q;  // nx x nx, symmetric positive semidefinite
  Eigen::MatrixXd R;  // nu x nu, symmetric positive definite
  int N = 1;          // horizon
  Eigen::VectorXd xmin, xmax, umin, umax;
  // Terminal weight: none (P empty, riccati false), a matrix, or the DARE's.
  Eigen::MatrixXd P;
  bool riccati = false;
  Eigen::MatrixXd terminal_H;  // rows on x_N (0 rows: none)
  Eigen::VectorXd terminal_h;
};

// A problem of kind mpqp or lti as a configuration gives it and a store keeps
// it: the source data (an LTI problem is condensed again at load, by the same
// code, so a store holds what the user wrote).
struct GeneralProblem {
  ProblemKind kind = ProblemKind::kMpqp;  // kMpqp or kLti
  std::string name;
  MpqpProblem mpqp;  // kMpqp
  LtiProblem lti;    // kLti

  int num_parameters() const {
    return kind == ProblemKind::kLti ? static_cast<int>(lti.A.rows()) : mpqp.num_parameters();
  }
  // Entries of z in the answer (an LTI problem's: u_0).
  int num_outputs() const {
    return kind == ProblemKind::kLti ? static_cast<int>(lti.B.cols()) : mpqp.num_outputs();
  }
};

// Validates with the field's name: "mpqp.H: must be symmetric", ...
Status check(const MpqpProblem& p);
Status check(const LtiProblem& p);

// The mpQP of a linear MPC, z = [u_0; ...; u_{N-1}], outputs = nu, and in Y
// (when given) the cost's part in th alone, sum_k x_k'Q x_k of the free
// response, so that 1/2 z'Hz + th'F'z + th'Y th is the MPC cost.
// Precondition: check(lti) passed. Fails only when the Riccati equation has
// no solution.
Result<MpqpProblem> mpqp_of(const LtiProblem& lti, Eigen::MatrixXd* Y = nullptr);
// The terminal weight the mpQP uses: P, the DARE's solution, or zero.
Result<Eigen::MatrixXd> terminal_weight(const LtiProblem& lti);

// The shared form: G = A, w = b, S = B, the box and Ath th <= bth as the
// domain (unit rows, the box's first: axis_bounds() reads it), Y the cost's
// part in th alone (zero when empty). A row of A that is zero only bounds th,
// so it joins the domain (it cannot be active); a zero row with zero B is
// dropped. Precondition: check(p) passed; fails when such a row reads
// 0 <= b_j with b_j < 0 (infeasible for every th).
Result<CondensedMpqp> condensed(const MpqpProblem& p, const Eigen::MatrixXd& Y = {});
Result<CondensedMpqp> condensed(const LtiProblem& lti);
Status check(const GeneralProblem& p);
Result<CondensedMpqp> condensed(const GeneralProblem& p);

}  // namespace flatmpc::index
