// The explicit solution of a problem of kind mpqp or lti (SPEC section 13),
// loaded from a store or made from built regions: per critical region its
// half-spaces over th, the affine law of the answer (the first outputs
// entries of z) and the cost, rebuilt from the region's active set by the
// same code the builder used (MpqpMaps::law), and point location by an R-tree
// over the regions' boxes, in any dimension up to kMaxParameters, with the
// exact test of SPEC section 2.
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
#include "flatmpc/index/status.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::index {

// One critical region {th : H th <= h} (unit rows) and its law.
struct SolutionRegion {
  std::vector<int> active;  // sorted rows of the condensed G
  std::vector<int> facets;  // candidate row ids of the rows of H
  RowMatrixX H;
  Eigen::VectorXd h;
  Eigen::MatrixXd F;  // answer z(th) = F th + g (outputs x p)
  Eigen::VectorXd g;
  Eigen::MatrixXd gamma;  // J(th) = th'gamma th + alpha'th + beta
  Eigen::VectorXd alpha;
  double beta = 0.0;
  ParamVector lower, upper;  // bounding box (contains the region)
  // Per row of H: the region across that facet by the builder's move rule
  // (the active set with the row toggled), or -1; and every region so
  // linked to this one (sorted). The coverage certificate looks there first.
  std::vector<int> neighbors;
  std::vector<int> facet_neighbor;

  // max_i (H_i th - h_i): <= kBoundaryTolerance means inside.
  double violation(const ParamVector& th) const;
  // violation(th), or any value above tol as soon as one row exceeds it.
  double violation_upto(const ParamVector& th, double tol) const;
};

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
  const CondensedMpqp& mpqp() const { return maps_.mpqp(); }
  const MpqpMaps& maps() const { return maps_; }
  const StoreFileInfo& file_info() const { return info_; }
  int num_parameters() const { return maps_.num_parameters(); }
  int num_outputs() const { return outputs_; }
  int num_regions() const { return static_cast<int>(regions_.size()); }
  // Precondition: 0 <= id < num_regions().
  const SolutionRegion& region(int id) const { return regions_[static_cast<std::size_t>(id)]; }
  const std::vector<SolutionRegion>& regions() const { return regions_; }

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
  ExplicitSolution(GeneralProblem p, MpqpMaps maps);
  GeneralProblem problem_;
  MpqpMaps maps_;
  int outputs_ = 0;
  std::vector<SolutionRegion> regions_;
  std::unique_ptr<Index> index_;
  int seed_ = 0;  // where walks start: the region at the domain's centre
  StoreFileInfo info_;
};

}  // namespace flatmpc::index
