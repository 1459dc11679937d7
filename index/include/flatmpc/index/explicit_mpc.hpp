// The explicit MPC loaded from a store: every critical region with its
// half-spaces, laws and cost rebuilt from its active set, the neighbours
// across its facets, and the control of a region at (x, psi).
//
// Thread-safety: an ExplicitMpc is immutable after load(); all const member
// functions are safe for concurrent readers.
#pragma once

#include <string>
#include <vector>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/control.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::index {

struct Region {
  std::vector<int> active;  // sorted rows of G
  std::vector<int> facets;  // candidate row ids of the half-spaces below
  RowMatrix6 H;             // unit rows: the region is {x : H x <= h}
  Eigen::VectorXd h;
  // The whole plan z* = Fz x + fz; its first kInputDim rows are the first
  // move (a copy of them took 168 bytes a region, 3.4 MB for the paper's
  // store).
  Eigen::MatrixXd Fz;
  Eigen::VectorXd fz;
  // J* = x'gamma x + alpha'x + beta. Stored although the QP's objective at
  // the plan gives it: that costs 45 ns more on every answer (the facade's
  // hinted walk went from 88 to 132 ns).
  Eigen::Matrix<double, kStateDim, kStateDim> gamma;
  Eigen::Matrix<double, kStateDim, 1> alpha;
  double beta = 0.0;
  StateVector lower, upper;    // bounding box
  std::vector<int> neighbors;  // regions across a facet (sorted, symmetric)
  // Per row of H: the region across that facet by the builder's move rule,
  // or -1 (the boundary of the feasible set or of X, or not found).
  std::vector<int> facet_neighbor;

  // max_i (H_i x - h_i): <= kBoundaryTolerance means inside (SPEC section 2).
  double violation(const StateVector& x) const { return (H * x - h).maxCoeff(); }
  // violation(x), or any value above tol as soon as one row exceeds it.
  double violation_upto(const StateVector& x, double tol) const;
  double cost(const StateVector& x) const { return x.dot(gamma * x) + alpha.dot(x) + beta; }
  // The first move v*_0 = F x + mu (F, mu: the first rows of Fz, fz).
  InputVector first_move(const StateVector& x) const {
    return Fz.topRows<kInputDim>() * x + fz.head<kInputDim>();
  }
  // Bytes this region holds, inline and on the heap (vectors' capacity).
  std::size_t memory_bytes() const;
};

class ExplicitMpc {
 public:
  static Result<ExplicitMpc> load(const std::string& path);
  static Result<ExplicitMpc> from_data(StoreData data, const StoreFileInfo& info = {});

  const Problem& problem() const { return problem_; }
  const CondensedMpqp& mpqp() const { return maps_.mpqp(); }
  const std::vector<Region>& regions() const { return regions_; }
  const StoreFileInfo& file_info() const { return info_; }
  // Distinct whole-plan laws and distinct first-move laws among the regions
  // (distinct_laws.hpp), counted at load.
  int distinct_plans() const { return distinct_plans_; }
  int distinct_first_moves() const { return distinct_first_moves_; }

  // The sequential search stopping at the first region containing x, testing
  // rows in order and leaving a region at its first row violated by more than
  // the boundary tolerance. A region holding x only within the tolerance
  // counts when no region holds it exactly (the least violated one wins).
  // -1 when none. candidates (optional) counts regions tested.
  int locate_first_hit(const StateVector& x, long long* candidates = nullptr) const;

  // The control of region id at x. Precondition: 0 <= id < regions().size().
  void control_in(int id, const StateVector& x, double psi, Control* out) const;
  // Bytes the regions hold (Region::memory_bytes summed; allocator overhead
  // not counted).
  std::size_t memory_bytes() const;

  // x clipped into the parameter box X (X is a box, see partition/config).
  StateVector clip_into_domain(const StateVector& x) const;

  // The answer for a state x no region holds: outside (strict mode), or in
  // nearest mode, with fallback = true, a law evaluated where it is valid:
  // at xc = clip_into_domain(x) when region clipped_region holds xc (the
  // caller's locator found it; -1: none), else the least-violated region's
  // law at the point of that region nearest to xc. Either way the plan is
  // feasible (in S_v); it is still projected onto S_v against round-off. An
  // affine law extrapolated far from its region can point the wrong way (a
  // vehicle falling at 60 m/s got zero thrust), so it is never evaluated
  // there. (index::evaluate() in locator.hpp locates and answers in one call.)
  EvalStatus evaluate_outside(const StateVector& x, double psi, LookupMode mode, Control* out,
                              int clipped_region = -1) const;

  // The region whose half-spaces x violates least (the nearest in that sense).
  int least_violated(const StateVector& x) const;
  // Projects each move of the plan onto S_v.
  void clip_plan_into_sv(Eigen::VectorXd* plan) const;

 private:
  ExplicitMpc(Problem p, MpqpMaps maps) : problem_(std::move(p)), maps_(std::move(maps)) {}
  // Rebuilds every region's half-spaces, laws and cost from its active set
  // (in parallel); consumes the stored active sets and facet ids.
  Status rebuild_regions(std::vector<StoredRegion>& stored);
  // One region; an error message, or empty.
  std::string rebuild_region(StoredRegion& s, int candidate_rows, Region* out) const;
  Problem problem_;
  MpqpMaps maps_;
  std::vector<Region> regions_;
  StoreFileInfo info_;
  int distinct_plans_ = 0, distinct_first_moves_ = 0;
};

}  // namespace flatmpc::index
