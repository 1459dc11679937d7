// The explicit MPC loaded from a store: every critical region with its
// half-spaces, laws and cost rebuilt from its active set, the neighbours
// across its facets, and the control of a region at (x, psi).
//
// Thread-safety: an ExplicitMpc is immutable after load(); all const member
// functions are safe for concurrent readers.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/control.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::index {
namespace internal {
struct RegionData;  // a region while the store loads (explicit_mpc.cpp)
}

// A critical region. Its rows, laws and neighbour lists are views into its
// ExplicitMpc's contiguous arrays (no heap block of its own: a lookup that
// leaves region 0 waits on fewer cache misses, and a region costs a third
// of the memory it took as an object of vectors and matrices); a Region is
// valid as long as its ExplicitMpc.
struct Region {
  std::span<const int> active;  // sorted rows of G
  std::span<const int> facets;  // candidate row ids of the half-spaces below
  // Unit rows: the region is {x : H x <= h}.
  Eigen::Map<const RowMatrix6> H{nullptr, 0, kStateDim};
  Eigen::Map<const Eigen::VectorXd> h{nullptr, 0};
  // The whole plan z* = Fz x + fz; its first kInputDim rows are the first
  // move.
  Eigen::Map<const Eigen::MatrixXd> Fz{nullptr, 0, kStateDim};
  Eigen::Map<const Eigen::VectorXd> fz{nullptr, 0};
  // J* = x'gamma x + alpha'x + beta. Stored although the QP's objective at
  // the plan gives it: that costs 45 ns more on every answer (the facade's
  // hinted walk went from 88 to 132 ns).
  Eigen::Map<const Eigen::Matrix<double, kStateDim, kStateDim>> gamma{nullptr};
  Eigen::Map<const Eigen::Matrix<double, kStateDim, 1>> alpha{nullptr};
  double beta = 0.0;
  StateVector lower, upper;        // bounding box
  std::span<const int> neighbors;  // regions across a facet (sorted, symmetric)
  // Per row of H: the region across that facet by the builder's move rule,
  // or -1 (the boundary of the feasible set or of X, or not found).
  std::span<const int> facet_neighbor;

  // max_i (H_i x - h_i): <= kBoundaryTolerance means inside (SPEC section 2).
  double violation(const StateVector& x) const { return (H * x - h).maxCoeff(); }
  // violation(x), or any value above tol as soon as one row exceeds it.
  double violation_upto(const StateVector& x, double tol) const;
  double cost(const StateVector& x) const { return x.dot(gamma * x) + alpha.dot(x) + beta; }
  // The first move v*_0 = F x + mu (F, mu: the first rows of Fz, fz).
  InputVector first_move(const StateVector& x) const {
    return Fz.topRows<kInputDim>() * x + fz.head<kInputDim>();
  }
};

class ExplicitMpc {
 public:
  static Result<ExplicitMpc> load(const std::string& path);
  static Result<ExplicitMpc> from_data(StoreData data, const StoreFileInfo& info = {});
  // Move-only: the regions are views into this object's arrays.
  ExplicitMpc(ExplicitMpc&&) = default;
  ExplicitMpc& operator=(ExplicitMpc&&) = default;
  ExplicitMpc(const ExplicitMpc&) = delete;
  ExplicitMpc& operator=(const ExplicitMpc&) = delete;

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
  // Reads only the region's law record (not its Region view): a cold answer
  // waits on one run of cache lines.
  void control_in(int id, const StateVector& x, double psi, Control* out) const;
  // Bytes the regions hold: the Region views and the arrays behind them.
  std::size_t memory_bytes() const;
  struct MemoryParts {
    std::size_t views = 0;  // the Region objects (spans, maps, boxes)
    std::size_t rows = 0;   // H and h
    std::size_t ids = 0;    // active sets, facets, facet neighbours, neighbours
    std::size_t laws = 0;   // law records
  };
  MemoryParts memory_parts() const;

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
  // Where the parts of a law record lie (in doubles, nz decisions): Fz
  // column-major, gamma, alpha, fz, beta, padded to an even size, so that
  // with laws_ 16-byte aligned every record and its matrices are too.
  struct LawLayout {
    explicit LawLayout(int nz)
        : gamma(kStateDim * nz),
          alpha(gamma + kStateDim * kStateDim),
          fz(alpha + kStateDim),
          beta(fz + nz),
          size(static_cast<std::size_t>((beta + 2) & ~1)) {}
    static constexpr int Fz = 0;
    int gamma, alpha, fz, beta;
    std::size_t size;
  };
  // Copies the loaded regions into the arrays below and makes the views;
  // empties regions as it goes.
  void pack(std::vector<internal::RegionData>& regions);
  Problem problem_;
  MpqpMaps maps_;
  // The arrays behind the regions: per region its H rows (row-major) then
  // h; its active set, facets, facet neighbours and neighbours; and the law
  // records (fz, Fz column-major, gamma, alpha, beta).
  std::vector<double> rows_;
  std::vector<int> ints_;
  std::vector<double> laws_;
  std::size_t law_size_ = 0;  // LawLayout::size: region id's record is at id * law_size_
  int nz_ = 0;                // decisions: rows of Fz
  std::vector<Region> regions_;
  StoreFileInfo info_;
  int distinct_plans_ = 0, distinct_first_moves_ = 0;
};

}  // namespace flatmpc::index
