// The explicit MPC loaded from a store: every critical region with its
// half-spaces, laws and cost rebuilt from its active set, the neighbours
// across its facets, and the control of a region at (x, psi).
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
#include "flatmpc/index/store.hpp"

namespace flatmpc::index {
namespace internal {
// The neighbours found while a store loads.
struct LoadedNeighbors {
  std::vector<int> facet_neighbor;          // per row, in the order of the regions' rows
  std::vector<std::vector<int>> of_region;  // sorted, symmetric
};

// An allocator whose resize() leaves the elements default-initialised
// (uninitialised, for numbers): a load sizes its arrays first and then
// writes every element over the cores, and a serial zero-fill before it,
// with the first touch of every page, was a sixth of a load's time.
template <class T>
struct UninitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = UninitAllocator<U>;
  };
  UninitAllocator() noexcept = default;
  template <class U>
  UninitAllocator(const UninitAllocator<U>&) noexcept {}
  template <class U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <class T>
using LoadArray = std::vector<T, UninitAllocator<T>>;
}  // namespace internal

// A region's law record: what an answer reads, in 50 doubles (400 bytes,
// 16-byte aligned). The rest of the plan is not kept (ExplicitMpc::plan_in
// solves it from the active set when asked): a vehicle applies only the
// first move, and the whole plan and a full gamma made the record 848 bytes
// of the paper store's 17 MB of laws.
struct LawRecord {
  static constexpr int kF = 0;       // F, 3 x 6 column-major: v*_0 = F x + mu
  static constexpr int kAlpha = 18;  // alpha
  static constexpr int kGamma = 24;  // gamma's upper triangle row by row, off-diagonal doubled
  static constexpr int kMu = 45;
  static constexpr int kBeta = 48;
  static constexpr int kSize = 50;
  // Fills a record from a region's law (the first kInputDim rows of its plan
  // and its cost).
  static void write(const ActiveSetLaw& law, double* record) {
    Eigen::Map<Eigen::Matrix<double, kInputDim, kStateDim>>(record + kF) =
        law.Fz.topRows<kInputDim>();
    Eigen::Map<InputVector>(record + kMu) = law.fz.head<kInputDim>();
    Eigen::Map<StateVector>(record + kAlpha) = law.alpha;
    double* g = record + kGamma;
    for (int i = 0; i < kStateDim; ++i) {
      for (int j = i; j < kStateDim; ++j) *g++ = (i == j ? 1.0 : 2.0) * law.gamma(i, j);
    }
    record[kBeta] = law.beta;
    record[kSize - 1] = 0.0;  // padding, to keep records 16-byte aligned
  }
  // J*(x) = x'gamma x + alpha'x + beta from a record.
  static double cost(const double* record, const StateVector& x) {
    const double* g = record + kGamma;
    double quadratic = 0.0;
    for (int i = 0; i < kStateDim; ++i) {
      double row = 0.0;
      for (int j = i; j < kStateDim; ++j) row += *g++ * x(j);
      quadratic += x(i) * row;
    }
    return quadratic + Eigen::Map<const StateVector>(record + kAlpha).dot(x) + record[kBeta];
  }
};

// A critical region: a view, made on demand (ExplicitMpc::region), of its
// rows, law record, box and id lists in its ExplicitMpc's contiguous arrays
// (no heap block of its own: a lookup that leaves region 0 waits on fewer
// cache misses). Valid as long as its ExplicitMpc.
struct Region {
  std::span<const int> active;  // sorted rows of G
  std::span<const int> facets;  // candidate row ids of the half-spaces below
  // Unit rows: the region is {x : H x <= h}.
  Eigen::Map<const RowMatrix6> H{nullptr, 0, kStateDim};
  Eigen::Map<const Eigen::VectorXd> h{nullptr, 0};
  // The first move v*_0 = F x + mu (the whole plan: ExplicitMpc::plan_in).
  Eigen::Map<const Eigen::Matrix<double, kInputDim, kStateDim>> F{nullptr};
  Eigen::Map<const InputVector> mu{nullptr};
  const double* law = nullptr;  // the law record (LawRecord)
  // Bounding box (contains the region).
  Eigen::Map<const StateVector> lower{nullptr}, upper{nullptr};
  std::span<const int> neighbors;  // regions across a facet (sorted, symmetric)
  // Per row of H: the region across that facet by the builder's move rule,
  // or -1 (the boundary of the feasible set or of X, or not found).
  std::span<const int> facet_neighbor;

  // max_i (H_i x - h_i): <= kBoundaryTolerance means inside (SPEC section 2).
  double violation(const StateVector& x) const { return (H * x - h).maxCoeff(); }
  // violation(x), or any value above tol as soon as one row exceeds it.
  double violation_upto(const StateVector& x, double tol) const;
  // J*(x) = x'gamma x + alpha'x + beta. Kept although the QP's objective at
  // the plan gives it: that costs 45 ns more on every answer.
  double cost(const StateVector& x) const { return LawRecord::cost(law, x); }
  InputVector first_move(const StateVector& x) const { return F * x + mu; }
};

class ExplicitMpc;

// The regions of an ExplicitMpc as an indexed range of views made on
// demand: a view is a few pointers, computed from a 16-byte slot (kept for
// every region they were 256 bytes a region: 5 MB of the paper store, 110 MB
// at Np = 5). Elements are Region values; `const Region& r = list[i]` keeps
// the view alive for r's scope. A list is valid while its ExplicitMpc is
// neither moved nor destroyed (the views it made stay valid across a move).
class RegionList {
 public:
  class iterator {
   public:
    using iterator_category = std::input_iterator_tag;
    using value_type = Region;
    using difference_type = std::ptrdiff_t;
    using pointer = void;
    using reference = Region;
    iterator(const ExplicitMpc* mpc, std::size_t id) : mpc_(mpc), id_(id) {}
    Region operator*() const;
    iterator& operator++() {
      ++id_;
      return *this;
    }
    bool operator==(const iterator& o) const { return id_ == o.id_; }
    bool operator!=(const iterator& o) const { return id_ != o.id_; }

   private:
    const ExplicitMpc* mpc_;
    std::size_t id_;
  };
  std::size_t size() const;
  bool empty() const { return size() == 0; }
  Region operator[](std::size_t id) const;  // id < size()
  Region front() const { return (*this)[0]; }
  iterator begin() const { return {mpc_, 0}; }
  iterator end() const { return {mpc_, size()}; }

 private:
  friend class ExplicitMpc;
  explicit RegionList(const ExplicitMpc* mpc) : mpc_(mpc) {}
  const ExplicitMpc* mpc_;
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
  const MpqpMaps& maps() const { return maps_; }
  RegionList regions() const { return RegionList(this); }
  int num_regions() const { return static_cast<int>(slots_.size()); }
  // Region id's view. Precondition: 0 <= id < num_regions().
  Region region(int id) const;
  const StoreFileInfo& file_info() const { return info_; }
  // Distinct whole-plan laws and distinct first-move laws among the regions
  // (distinct_laws.hpp), counted on the first call (75 ms for the paper's
  // store, a sixth of a load, and only `info` and /v1/store ask).
  int distinct_plans() const { return distinct_counts().plans; }
  int distinct_first_moves() const { return distinct_counts().first_moves; }

  // The sequential search stopping at the first region containing x, testing
  // rows in order and leaving a region at its first row violated by more than
  // the boundary tolerance. A region holding x only within the tolerance
  // counts when no region holds it exactly (the least violated one wins).
  // -1 when none. candidates (optional) counts regions tested.
  int locate_first_hit(const StateVector& x, long long* candidates = nullptr) const;

  // The control of region id at x, out->sequence left empty. Precondition:
  // 0 <= id < regions().size(). Reads only the region's law record (not its
  // Region view): a cold answer waits on one run of cache lines.
  void control_in(int id, const StateVector& x, double psi, Control* out) const;
  // The whole plan z* of region id at x, from its active set (about 3 us);
  // its first move is the record's, bit for bit. Precondition as control_in.
  void plan_in(int id, const StateVector& x, Eigen::VectorXd* plan) const;
  // Bytes the regions hold: the Region views and the arrays behind them.
  std::size_t memory_bytes() const;
  struct MemoryParts {
    std::size_t views = 0;  // what views are made from: slots and boxes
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
  ExplicitMpc(Problem p, MpqpMaps maps) : problem_(std::move(p)), maps_(std::move(maps)) {}
  // Copies the loaded regions' ids into ints_ and makes the views over the
  // arrays (rows_ and laws_ are filled by then; region k's rows start at row
  // row_first[k]); empties stored and the neighbour lists as it goes.
  void make_views(std::vector<StoredRegion>& stored, const std::vector<std::size_t>& row_first,
                  internal::LoadedNeighbors& neighbors);
  Problem problem_;
  MpqpMaps maps_;
  // The arrays behind the regions: per region its H rows (row-major) then
  // h; its active set, facets, facet neighbours and neighbours; and the law
  // records (LawRecord; region id's at id * LawRecord::kSize).
  internal::LoadArray<double> rows_;
  internal::LoadArray<int> ints_;
  internal::LoadArray<double> laws_;
  internal::LoadArray<double> boxes_;  // per region lower then upper
  // Per region: where its rows and ids start, and how many there are.
  struct Slot {
    std::uint32_t row;        // first row: rows_ from (kStateDim + 1) * row
    std::uint32_t ints;       // first id in ints_: active, facets, neighbours, facet neighbours
    std::uint16_t rows;       // rows = facets = facet neighbours
    std::uint16_t active;     // rows of G active
    std::uint32_t neighbors;  // neighbours
  };
  static_assert(sizeof(Slot) == 16);
  std::vector<Slot> slots_;
  StoreFileInfo info_;
  struct DistinctCounts {
    std::once_flag once;
    int plans = 0, first_moves = 0;
  };
  const DistinctCounts& distinct_counts() const;
  std::unique_ptr<DistinctCounts> distinct_ = std::make_unique<DistinctCounts>();
};

inline Region ExplicitMpc::region(int id) const {
  const Slot& s = slots_[static_cast<std::size_t>(id)];
  const double* rows = rows_.data() + (kStateDim + 1) * static_cast<std::size_t>(s.row);
  const int* ids = ints_.data() + s.ints;
  const double* rec = laws_.data() + static_cast<std::size_t>(id) * LawRecord::kSize;
  const double* box = boxes_.data() + 2 * kStateDim * static_cast<std::size_t>(id);
  const std::size_t m = s.rows;
  return {std::span<const int>(ids, s.active),
          std::span<const int>(ids + s.active, m),
          Eigen::Map<const RowMatrix6>(rows, s.rows, kStateDim),
          Eigen::Map<const Eigen::VectorXd>(rows + kStateDim * m, s.rows),
          Eigen::Map<const Eigen::Matrix<double, kInputDim, kStateDim>>(rec + LawRecord::kF),
          Eigen::Map<const InputVector>(rec + LawRecord::kMu),
          rec,
          Eigen::Map<const StateVector>(box),
          Eigen::Map<const StateVector>(box + kStateDim),
          std::span<const int>(ids + s.active + m, s.neighbors),
          std::span<const int>(ids + s.active + m + s.neighbors, m)};
}

inline std::size_t RegionList::size() const {
  return static_cast<std::size_t>(mpc_->num_regions());
}
inline Region RegionList::operator[](std::size_t id) const {
  return mpc_->region(static_cast<int>(id));
}
inline Region RegionList::iterator::operator*() const {
  return mpc_->region(static_cast<int>(id_));
}

}  // namespace flatmpc::index
