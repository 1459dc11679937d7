// The quadcopter's explicit MPC loaded from a store (SPEC section 1): its
// regions in a RegionTable (the problem-independent part: half-spaces, laws
// and cost rebuilt from each active set, neighbours across the facets), and
// on top what is the quadcopter's: the control of a region at (x, psi)
// through the flatness map, the whole plan, and the nearest mode.
//
// Thread-safety: an ExplicitMpc is immutable after load(); all const member
// functions are safe for concurrent readers.
#pragma once

#include <cstdint>
#include <iterator>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/control.hpp"
#include "flatmpc/index/region_table.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::index {

// A critical region of the quadcopter's store: a view with fixed-size rows
// (RegionView<6, 3>, region_table.hpp), its answer the first move
// v*_0 = F x + mu (the whole plan: ExplicitMpc::plan_in).
using Region = RegionView<kStateDim, kInputDim>;
// The regions of an ExplicitMpc as an indexed range of views made on demand.
using RegionList = RegionRange<kStateDim, kInputDim>;

// The quadcopter's problem kind on the problem-independent RegionTable: the
// first move's law and the flatness map to u (control_in), the whole plan,
// and the nearest mode's fallback for states no region holds.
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
  const CondensedMpqp& mpqp() const { return table_.mpqp(); }
  const MpqpMaps& maps() const { return table_.maps(); }
  // The problem-independent regions beneath.
  const RegionTable& table() const { return table_; }
  RegionList regions() const { return table_.range<kStateDim, kInputDim>(); }
  int num_regions() const { return table_.num_regions(); }
  // Region id's view. Precondition: 0 <= id < num_regions().
  Region region(int id) const;
  const StoreFileInfo& file_info() const { return info_; }
  // Distinct whole-plan laws and distinct first-move laws among the regions
  // (distinct_laws.hpp), counted on the first call (75 ms for the paper's
  // store, a sixth of a load, and only `info` and /v1/store ask).
  int distinct_plans() const { return distinct_counts().plans; }
  int distinct_first_moves() const { return distinct_counts().first_moves; }

  // The sequential search (RegionTable::locate_first_hit) over the 6-D views.
  int locate_first_hit(const StateVector& x, long long* candidates = nullptr) const;

  // The control of region id at x, out->sequence left empty. Precondition:
  // 0 <= id < regions().size(). Reads only the region's law record (not its
  // Region view): a cold answer waits on one run of cache lines.
  void control_in(int id, const StateVector& x, double psi, Control* out) const;
  // The whole plan z* of region id at x, from its active set (about 3 us);
  // its first move is the record's, bit for bit. Precondition as control_in.
  void plan_in(int id, const StateVector& x, Eigen::VectorXd* plan) const;
  // Bytes the regions hold: the Region views and the arrays behind them.
  std::size_t memory_bytes() const { return table_.memory_bytes(); }
  using MemoryParts = RegionTable::MemoryParts;
  MemoryParts memory_parts() const { return table_.memory_parts(); }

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
  // there. kFailed, out partly written, when the nearest point or the
  // projection does not converge: an unknown is not an answer.
  // (index::evaluate() in locator.hpp locates and answers in one call.)
  EvalStatus evaluate_outside(const StateVector& x, double psi, LookupMode mode, Control* out,
                              int clipped_region = -1, Detail detail = Detail::kFirstMove) const;

  // The region whose half-spaces x violates least (the nearest in that sense).
  int least_violated(const StateVector& x) const;
  // Projects each move of the plan onto S_v; false (the plan partly
  // projected) when a projection did not converge.
  bool clip_plan_into_sv(Eigen::VectorXd* plan) const;

 private:
  ExplicitMpc(Problem p, RegionTable table) : problem_(std::move(p)), table_(std::move(table)) {}
  Problem problem_;
  RegionTable table_;
  StoreFileInfo info_;
  struct DistinctCounts {
    std::once_flag once;
    int plans = 0, first_moves = 0;
  };
  const DistinctCounts& distinct_counts() const;
  std::unique_ptr<DistinctCounts> distinct_ = std::make_unique<DistinctCounts>();
};

inline Region ExplicitMpc::region(int id) const {
  return table_.view<kStateDim, kInputDim>(id);
}

}  // namespace flatmpc::index
