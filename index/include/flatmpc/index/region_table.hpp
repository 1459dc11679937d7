// The problem-independent explicit solution of an mpQP (mpqp.hpp), whatever
// the problem kind: every critical region rebuilt from its active set by
// the builder's own code (MpqpMaps::law), its unit half-spaces, the affine
// law of the answer (the first `outputs` entries of z) and the cost, its
// bounding box, and the regions across its facets by the builder's move
// rule. Kept in a few contiguous arrays; a region is a view made on demand.
//
// The problem kinds sit on top (SPEC section 13): the quadcopter's
// ExplicitMpc (6 parameters, the first move v_0 and the flatness map to
// u), and ExplicitSolution for the mpqp and lti kinds. Views are typed by
// the dimensions: RegionView<6, 3> has fixed-size rows for the quadcopter's
// locators, RegionView<Dynamic, Dynamic> serves any kind.
//
// Thread-safety: immutable after build(); all const members are safe for
// concurrent readers.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/status.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::index {
namespace internal {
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

// Where a region's law record keeps its parts, for p parameters and k
// outputs: F (k x p, column-major: answer = F x + mu), alpha (p), gamma's
// upper triangle row by row with the off-diagonal entries doubled, mu (k),
// beta, padded to an even size (records stay 16-byte aligned). The
// quadcopter's record (p = 6, k = 3) is LawRecord below, 50 doubles.
struct LawLayout {
  int p = 0, k = 0;
  constexpr int F() const { return 0; }
  constexpr int alpha() const { return k * p; }
  constexpr int gamma() const { return k * p + p; }
  constexpr int mu() const { return gamma() + p * (p + 1) / 2; }
  constexpr int beta() const { return mu() + k; }
  constexpr int size() const { return (beta() + 2) / 2 * 2; }
  // Fills a record from a region's law (the first k rows of its plan and
  // its cost).
  void write(const ActiveSetLaw& law, double* record) const;
  // J*(x) = x'gamma x + alpha'x + beta from a record (x of size p).
  template <class V>
  double cost(const double* record, const V& x) const {
    const double* g = record + gamma();
    double quadratic = 0.0, linear = 0.0;
    for (int i = 0; i < p; ++i) {
      double row = 0.0;
      for (int j = i; j < p; ++j) row += *g++ * x(j);
      quadratic += x(i) * row;
      linear += record[alpha() + i] * x(i);
    }
    return quadratic + linear + record[beta()];
  }
};

// The quadcopter's record: what an answer reads, in 50 doubles (400 bytes).
// The rest of the plan is not kept (ExplicitMpc::plan_in solves it from the
// active set when asked): a vehicle applies only the first move, and the
// whole plan and a full gamma made the record 848 bytes of the paper
// store's 17 MB of laws.
struct LawRecord {
  static constexpr LawLayout kLayout{kStateDim, kInputDim};
  static constexpr int kF = kLayout.F();  // F, 3 x 6 column-major: v*_0 = F x + mu
  static constexpr int kAlpha = kLayout.alpha();
  static constexpr int kGamma = kLayout.gamma();
  static constexpr int kMu = kLayout.mu();
  static constexpr int kBeta = kLayout.beta();
  static constexpr int kSize = kLayout.size();
  // J*(x) = x'gamma x + alpha'x + beta, summed as LawLayout::cost but with
  // alpha'x as one fixed-size product.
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
static_assert(LawRecord::kAlpha == 18 && LawRecord::kGamma == 24 && LawRecord::kMu == 45 &&
              LawRecord::kBeta == 48 && LawRecord::kSize == 50);

// A critical region {x : H x <= h}: a view of its rows, law record, box
// and id lists in its RegionTable's arrays (no heap block of its own: a
// lookup that leaves region 0 waits on fewer cache misses). Valid as long
// as its table. P and K are the parameters and outputs, fixed (the
// quadcopter's 6 and 3) or Eigen::Dynamic.
template <int P, int K>
struct RegionView {
  using Rows = Eigen::Matrix<double, Eigen::Dynamic, P, Eigen::RowMajor>;
  using Vector = Eigen::Matrix<double, P, 1>;
  std::span<const int> active;  // sorted rows of G
  std::span<const int> facets;  // candidate row ids of the half-spaces below
  // Unit rows: the region is {x : H x <= h}.
  Eigen::Map<const Rows> H{nullptr, 0, P == Eigen::Dynamic ? 0 : P};
  Eigen::Map<const Eigen::VectorXd> h{nullptr, 0};
  // The answer F x + mu (the quadcopter's first move v*_0).
  Eigen::Map<const Eigen::Matrix<double, K, P>> F{nullptr, K == Eigen::Dynamic ? 0 : K,
                                                  P == Eigen::Dynamic ? 0 : P};
  Eigen::Map<const Eigen::Matrix<double, K, 1>> mu{nullptr, K == Eigen::Dynamic ? 0 : K};
  const double* law = nullptr;  // the law record (LawLayout)
  // Bounding box (contains the region).
  Eigen::Map<const Vector> lower{nullptr, P == Eigen::Dynamic ? 0 : P};
  Eigen::Map<const Vector> upper{nullptr, P == Eigen::Dynamic ? 0 : P};
  std::span<const int> neighbors;  // regions across a facet (sorted, symmetric)
  // Per row of H: the region across that facet by the builder's move rule,
  // or -1 (the boundary of the feasible set or of the domain, or not found).
  std::span<const int> facet_neighbor;

  // max_i (H_i x - h_i): <= kBoundaryTolerance means inside (SPEC section 2).
  template <class V>
  double violation(const V& x) const {
    if (H.rows() == 0) return -INFINITY;
    return (H * x - h).maxCoeff();
  }
  // violation(x), or any value above tol as soon as one row exceeds it.
  template <class V>
  double violation_upto(const V& x, double tol) const;
  // J*(x) = x'gamma x + alpha'x + beta.
  template <class V>
  double cost(const V& x) const {
    if constexpr (P == kStateDim && K == kInputDim) {
      return LawRecord::cost(law, x);
    } else {
      return LawLayout{static_cast<int>(F.cols()), static_cast<int>(F.rows())}.cost(law, x);
    }
  }
  template <class V>
  Eigen::Matrix<double, K, 1> first_move(const V& x) const {
    return F * x + mu;
  }
};

template <int P, int K>
template <class V>
double RegionView<P, K>::violation_upto(const V& x, double tol) const {
  double worst = -INFINITY;
  for (Eigen::Index i = 0; i < H.rows(); ++i) {
    worst = std::max(worst, H.row(i).dot(x) - h(i));
    if (worst > tol) return worst;
  }
  return worst;
}
// Compiled once (region_table.cpp) for the quadcopter's lookups: a call,
// not code inlined into every locator's loop (inlined, the R-tree's cold
// median rose from 170 to 221 ns).
extern template double RegionView<kStateDim, kInputDim>::violation_upto<StateVector>(
    const StateVector&, double) const;

template <int P, int K>
class RegionRange;

class RegionTable {
 public:
  // Every stored region rebuilt from its active set (split over the
  // cores), the neighbours across its facets found, and the stored copies
  // emptied as the arrays fill (no second copy of a large store at the
  // peak). outputs: the answer's entries of z (the first ones). kCorrupt
  // when a region's set is dependent, a facet id names no half-space, two
  // regions share a set, or a box has the wrong dimension.
  static Result<RegionTable> build(MpqpMaps maps, int outputs, std::vector<StoredRegion>& stored);
  RegionTable(RegionTable&&) = default;
  RegionTable& operator=(RegionTable&&) = default;
  RegionTable(const RegionTable&) = delete;
  RegionTable& operator=(const RegionTable&) = delete;

  const MpqpMaps& maps() const { return maps_; }
  const CondensedMpqp& mpqp() const { return maps_.mpqp(); }
  int num_parameters() const { return law_.p; }
  int num_outputs() const { return law_.k; }
  int num_regions() const { return static_cast<int>(slots_.size()); }
  const LawLayout& law_layout() const { return law_; }
  // Region id's law record. Precondition: 0 <= id < num_regions().
  const double* law(int id) const {
    return laws_.data() + static_cast<std::size_t>(id) * static_cast<std::size_t>(law_.size());
  }
  // Region id's view. Preconditions: 0 <= id < num_regions(); P and K
  // Dynamic or the table's dimensions.
  template <int P, int K>
  RegionView<P, K> view(int id) const;
  template <int P, int K>
  RegionRange<P, K> range() const;

  // The sequential search stopping at the first region containing x, testing
  // rows in order and leaving a region at its first row violated by more than
  // the boundary tolerance. A region holding x only within the tolerance
  // counts when no region holds it exactly (the least violated one wins).
  // -1 when none. candidates (optional) counts regions tested.
  template <int P, int K, class V>
  int locate_first_hit(const V& x, long long* candidates = nullptr) const;
  // The region whose half-spaces x violates least (the nearest in that sense).
  template <int P, int K, class V>
  int least_violated(const V& x) const;

  struct MemoryParts {
    std::size_t views = 0;  // what views are made from: slots and boxes
    std::size_t rows = 0;   // H and h
    std::size_t ids = 0;    // active sets, facets, facet neighbours, neighbours
    std::size_t laws = 0;   // law records
  };
  MemoryParts memory_parts() const;
  std::size_t memory_bytes() const;

 private:
  explicit RegionTable(MpqpMaps maps) : maps_(std::move(maps)) {}
  MpqpMaps maps_;
  LawLayout law_;
  // The arrays behind the regions: per region its H rows (row-major) then
  // h; its active set, facets, neighbours and facet neighbours; the law
  // records; the boxes (lower then upper).
  internal::LoadArray<double> rows_;
  internal::LoadArray<int> ints_;
  internal::LoadArray<double> laws_;
  internal::LoadArray<double> boxes_;
  // Per region: where its rows and ids start, and how many there are.
  struct Slot {
    std::uint32_t row;        // first row: rows_ from (p + 1) * row
    std::uint32_t ints;       // first id in ints_: active, facets, neighbours, facet neighbours
    std::uint16_t rows;       // rows = facets = facet neighbours
    std::uint16_t active;     // rows of G active
    std::uint32_t neighbors;  // neighbours
  };
  static_assert(sizeof(Slot) == 16);
  std::vector<Slot> slots_;
  struct Loader;
};

// The regions of a table as an indexed range of views made on demand (a
// view is a few pointers, computed from a 16-byte slot: kept for every
// region they were 256 bytes a region, 5 MB of the paper store). Elements
// are view values; `const RegionView<P, K>& r = list[i]` keeps the view
// alive for r's scope. Valid while its table is neither moved nor
// destroyed (the views it made stay valid across a move).
template <int P, int K>
class RegionRange {
 public:
  using value_type = RegionView<P, K>;
  class iterator {
   public:
    using iterator_category = std::input_iterator_tag;
    using value_type = RegionView<P, K>;
    using difference_type = std::ptrdiff_t;
    using pointer = void;
    using reference = RegionView<P, K>;
    iterator(const RegionTable* table, int id) : table_(table), id_(id) {}
    RegionView<P, K> operator*() const { return table_->view<P, K>(id_); }
    iterator& operator++() {
      ++id_;
      return *this;
    }
    bool operator==(const iterator& o) const { return id_ == o.id_; }
    bool operator!=(const iterator& o) const { return id_ != o.id_; }

   private:
    const RegionTable* table_;
    int id_;
  };
  explicit RegionRange(const RegionTable* table) : table_(table) {}
  std::size_t size() const { return static_cast<std::size_t>(table_->num_regions()); }
  bool empty() const { return size() == 0; }
  RegionView<P, K> operator[](std::size_t id) const {
    return table_->view<P, K>(static_cast<int>(id));
  }
  RegionView<P, K> front() const { return (*this)[0]; }
  iterator begin() const { return {table_, 0}; }
  iterator end() const { return {table_, table_->num_regions()}; }

 private:
  const RegionTable* table_;
};

template <int P, int K>
RegionView<P, K> RegionTable::view(int id) const {
  const Slot& s = slots_[static_cast<std::size_t>(id)];
  // Fixed dimensions are compile-time constants here: a view is made for
  // every region a lookup tests, and the runtime sizes' products cost the
  // sequential search a sixth of its time.
  constexpr bool kFixed = P != Eigen::Dynamic && K != Eigen::Dynamic;
  const int p = kFixed ? P : law_.p, k = kFixed ? K : law_.k;
  const std::size_t record = kFixed ? LawLayout{P, K}.size() : law_.size();
  const double* rows =
      rows_.data() + static_cast<std::size_t>(p + 1) * static_cast<std::size_t>(s.row);
  const int* ids = ints_.data() + s.ints;
  const double* rec = laws_.data() + static_cast<std::size_t>(id) * record;
  const double* box =
      boxes_.data() + 2 * static_cast<std::size_t>(p) * static_cast<std::size_t>(id);
  const std::size_t m = s.rows;
  const auto em = static_cast<Eigen::Index>(m);
  return {std::span<const int>(ids, s.active),
          std::span<const int>(ids + s.active, m),
          Eigen::Map<const typename RegionView<P, K>::Rows>(rows, em, p),
          Eigen::Map<const Eigen::VectorXd>(rows + static_cast<std::size_t>(p) * m, em),
          Eigen::Map<const Eigen::Matrix<double, K, P>>(rec + law_.F(), k, p),
          Eigen::Map<const Eigen::Matrix<double, K, 1>>(rec + law_.mu(), k),
          rec,
          Eigen::Map<const typename RegionView<P, K>::Vector>(box, p),
          Eigen::Map<const typename RegionView<P, K>::Vector>(box + p, p),
          std::span<const int>(ids + s.active + m, s.neighbors),
          std::span<const int>(ids + s.active + m + s.neighbors, m)};
}

template <int P, int K>
RegionRange<P, K> RegionTable::range() const {
  return RegionRange<P, K>(this);
}

// locate_first_hit and least_violated are compiled (region_table.cpp) for
// RegionView<6, 3> with a StateVector and RegionView<Dynamic, Dynamic> with
// a ParamVector.

}  // namespace flatmpc::index
