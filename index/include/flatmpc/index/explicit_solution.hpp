// The explicit solution of a problem of kind mpqp or lti (SPEC section 13),
// loaded from a store or made from built regions: its regions in a
// RegionTable (per critical region its half-spaces over th, the affine law
// of the answer, the first outputs entries of z, and the cost, rebuilt from
// the region's active set by the same code the builder used), and point
// location by a walk over the facet links and an R-tree over the regions'
// boxes, in any dimension up to kMaxParameters, with the exact test of SPEC
// section 2.
//
// Thread-safety: immutable after creation; all const members are safe for
// concurrent readers.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/control.hpp"
#include "flatmpc/index/mpqp_problem.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/region_table.hpp"
#include "flatmpc/index/status.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::index {

// One critical region {th : H th <= h} (unit rows) and its law z = F th + mu
// (the answer's entries), a view into the solution's RegionTable.
using SolutionRegion = RegionView<Eigen::Dynamic, Eigen::Dynamic>;

struct SolutionAnswer {
  int region = -1;
  Eigen::VectorXd z;  // the answer's entries of z*(th)
  double cost = 0.0;  // J*(th), the optimal value
};

class ExplicitSolution {
 public:
  static Result<ExplicitSolution> load(const std::string& path);
  // data.kind must be kMpqp or kLti.
  static Result<ExplicitSolution> from_data(StoreData data, const StoreFileInfo& info = {});
  ExplicitSolution(ExplicitSolution&&) noexcept;
  ExplicitSolution& operator=(ExplicitSolution&&) noexcept;
  ~ExplicitSolution();

  const GeneralProblem& problem() const { return problem_; }
  const CondensedMpqp& mpqp() const { return table_.mpqp(); }
  const MpqpMaps& maps() const { return table_.maps(); }
  // The problem-independent regions beneath.
  const RegionTable& table() const { return table_; }
  const StoreFileInfo& file_info() const { return info_; }
  int num_parameters() const { return table_.num_parameters(); }
  int num_outputs() const { return table_.num_outputs(); }
  int num_regions() const { return table_.num_regions(); }
  // Precondition: 0 <= id < num_regions().
  SolutionRegion region(int id) const { return table_.view<Eigen::Dynamic, Eigen::Dynamic>(id); }
  RegionRange<Eigen::Dynamic, Eigen::Dynamic> regions() const {
    return table_.range<Eigen::Dynamic, Eigen::Dynamic>();
  }

  // The region holding th (the least violated within the boundary
  // tolerance when none holds it exactly), or -1; candidates (optional)
  // counts regions tested. Precondition: th has num_parameters() entries.
  // A walk from the region at the domain's centre across the most violated
  // facet to the region the move rule names there, at most kMaxWalk steps;
  // where it cannot go on (no region named across, a region seen before),
  // the R-tree answers.
  int locate(const ParamVector& th, long long* candidates = nullptr) const;
  static constexpr int kMaxWalk = 64;
  // The R-tree alone: every region whose box holds th, until one holds it.
  int locate_rtree(const ParamVector& th, long long* candidates = nullptr) const;
  // The sequential search in id order, stopping at the first region that
  // holds th strictly (the baseline of `bench`); the same choice otherwise.
  int locate_linear(const ParamVector& th, long long* candidates = nullptr) const;
  // Region id's answer at th.
  void answer_in(int id, const ParamVector& th, SolutionAnswer* out) const;
  // Locates and answers: kOk, kOutsideFeasibleSet (no region holds th), or
  // kInvalidInput (wrong size or a non-finite entry; out untouched).
  EvalStatus solve(const ParamVector& th, SolutionAnswer* out) const;
  // Bytes the regions and the R-tree hold.
  std::size_t memory_bytes() const;

 private:
  struct Index;
  ExplicitSolution(GeneralProblem p, RegionTable table);
  GeneralProblem problem_;
  RegionTable table_;
  std::unique_ptr<Index> index_;
  int seed_ = 0;  // where walks start: the region at the domain's centre
  StoreFileInfo info_;
};

}  // namespace flatmpc::index
