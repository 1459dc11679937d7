// The problem-independent RegionTable (index/region_table.hpp), held
// against its oracle: MpqpMaps::law of each stored active set (the rows,
// the answer's law and the cost the builder computed), the move rule for
// the facet links, and the sequential search by brute force. Also: what a
// corrupt list of regions gets (kCorrupt, one line).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "flatmpc/index/active_set_law.hpp"
#include "flatmpc/index/move_rule.hpp"
#include "flatmpc/index/mpqp_problem.hpp"
#include "flatmpc/index/region_table.hpp"
#include "flatmpc/partition/builder.hpp"

namespace flatmpc {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using View = index::RegionView<Eigen::Dynamic, Eigen::Dynamic>;

// ParametricDAQP.jl's "Violated Facet-to-facet" problem with two outputs
// of its three variables: 12 regions over 2 parameters.
index::GeneralProblem facet_to_facet() {
  index::GeneralProblem g;
  g.kind = index::ProblemKind::kMpqp;
  index::MpqpProblem& p = g.mpqp;
  p.H = MatrixXd::Identity(3, 3);
  p.f = VectorXd::Zero(3);
  p.F = MatrixXd::Zero(3, 2);
  p.A.resize(6, 3);
  p.A << 1, 0, -1, -1, 0, -1, 0, 1, -1, 0, -1, -1, 0.75, 0.64, -1, -0.75, -0.64, -1;
  p.b = VectorXd::Constant(6, -1.0);
  p.B.resize(6, 2);
  p.B << 1, 0, -1, 0, 0, -1, 0, 1, 1, 0, -1, 0;
  p.thmin = VectorXd::Constant(2, -1.5);
  p.thmax = VectorXd::Constant(2, 1.5);
  p.Ath.resize(0, 2);
  p.outputs = 2;
  return g;
}

struct Built {
  index::GeneralProblem problem;
  index::StoreData data;
};

Built build_facet_to_facet() {
  Built b{facet_to_facet(), {}};
  partition::ExplorerOptions o;
  o.threads = 2;
  auto built = partition::build_partition(b.problem, o);
  EXPECT_TRUE(built.ok()) << built.error().message;
  b.data = std::move(built.value().data);
  return b;
}

index::Result<index::RegionTable> table_of(const index::GeneralProblem& p,
                                           std::vector<index::StoredRegion> regions) {
  auto q = index::condensed(p);
  EXPECT_TRUE(q.ok());
  auto maps = index::MpqpMaps::create(q.value());
  EXPECT_TRUE(maps.ok());
  return index::RegionTable::build(std::move(maps).value(), p.num_outputs(), regions);
}

TEST(RegionTable, ViewsHoldEachActiveSetsRowsLawAndCost) {
  const Built b = build_facet_to_facet();
  ASSERT_EQ(b.data.regions.size(), 12u);
  auto table = table_of(b.problem, b.data.regions);
  ASSERT_TRUE(table.ok()) << table.error().message;
  const index::RegionTable& t = table.value();
  ASSERT_EQ(t.num_regions(), 12);
  EXPECT_EQ(t.num_parameters(), 2);
  EXPECT_EQ(t.num_outputs(), 2);
  for (int k = 0; k < t.num_regions(); ++k) {
    const index::StoredRegion& s = b.data.regions[static_cast<std::size_t>(k)];
    const View r = t.view<Eigen::Dynamic, Eigen::Dynamic>(k);
    const auto law = t.maps().law(s.active);
    ASSERT_TRUE(law.has_value());
    EXPECT_TRUE(std::equal(r.active.begin(), r.active.end(), s.active.begin(), s.active.end()));
    ASSERT_EQ(r.H.rows(), static_cast<Eigen::Index>(s.facets.size()));
    for (std::size_t i = 0; i < s.facets.size(); ++i) {
      const auto row = static_cast<Eigen::Index>(i);
      EXPECT_EQ(r.H.row(row), law->rows.row(s.facets[i])) << "region " << k << " row " << i;
      EXPECT_EQ(r.h(row), law->rhs(s.facets[i]));
    }
    EXPECT_EQ(MatrixXd(r.F), MatrixXd(law->Fz.topRows(2)));
    EXPECT_EQ(VectorXd(r.mu), VectorXd(law->fz.head(2)));
    EXPECT_EQ(VectorXd(r.lower), VectorXd(s.lower));
    EXPECT_EQ(VectorXd(r.upper), VectorXd(s.upper));
    // The record's packed cost against the law's own quadratic form.
    const VectorXd x = 0.5 * (VectorXd(s.lower) + VectorXd(s.upper));
    const double want = x.dot(law->gamma * x) + law->alpha.dot(x) + law->beta;
    EXPECT_NEAR(r.cost(x), want, 1e-12 * std::max(1.0, std::abs(want)));
  }
}

TEST(RegionTable, FacetLinksFollowTheMoveRuleAndAreSymmetric) {
  const Built b = build_facet_to_facet();
  auto table = table_of(b.problem, b.data.regions);
  ASSERT_TRUE(table.ok()) << table.error().message;
  const index::RegionTable& t = table.value();
  const int m = t.mpqp().num_constraints();
  int links = 0;
  for (int k = 0; k < t.num_regions(); ++k) {
    const View r = t.view<Eigen::Dynamic, Eigen::Dynamic>(k);
    for (std::size_t i = 0; i < r.facets.size(); ++i) {
      const int across = r.facet_neighbor[i];
      if (across < 0) continue;
      ++links;
      ASSERT_LT(r.facets[i], m) << "a link across a row of the domain";
      const View o = t.view<Eigen::Dynamic, Eigen::Dynamic>(across);
      // The set across is r's with the facet's row toggled (and perhaps a
      // row dropped: the move rule's swap), and holds the facet reversed.
      bool named = false;
      index::for_each_moved_set(r.active, r.facets[i], [&](int drop) {
        named = named || index::moved_set(r.active, r.facets[i], drop) ==
                             std::vector<int>(o.active.begin(), o.active.end());
        return named;
      });
      EXPECT_TRUE(named) << "region " << k << " facet " << i;
      bool reversed = false;
      for (Eigen::Index j = 0; j < o.H.rows(); ++j) {
        reversed =
            reversed ||
            ((o.H.row(j) + r.H.row(static_cast<Eigen::Index>(i))).cwiseAbs().maxCoeff() <= 1e-7 &&
             std::abs(o.h(j) + r.h(static_cast<Eigen::Index>(i))) <= 1e-7);
      }
      EXPECT_TRUE(reversed) << "region " << k << " facet " << i;
      EXPECT_TRUE(std::binary_search(r.neighbors.begin(), r.neighbors.end(), across));
      EXPECT_TRUE(std::binary_search(o.neighbors.begin(), o.neighbors.end(), k));
    }
  }
  EXPECT_GT(links, 12);  // every region of this partition has a neighbour
}

TEST(RegionTable, SequentialSearchIsTheBruteForceChoice) {
  const Built b = build_facet_to_facet();
  auto table = table_of(b.problem, b.data.regions);
  ASSERT_TRUE(table.ok()) << table.error().message;
  const index::RegionTable& t = table.value();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.6, 1.6);
  for (int s = 0; s < 2000; ++s) {
    const index::ParamVector x = (index::ParamVector(2) << u(rng), u(rng)).finished();
    // Brute force: the lowest id holding x exactly, else the least
    // violated within the boundary tolerance, else none.
    int exact = -1, loose = -1, nearest = -1;
    double loose_v = INFINITY, nearest_v = INFINITY;
    for (int k = 0; k < t.num_regions(); ++k) {
      const View r = t.view<Eigen::Dynamic, Eigen::Dynamic>(k);
      const double v = (MatrixXd(r.H) * VectorXd(x) - VectorXd(r.h)).maxCoeff();
      if (v <= 0.0 && exact < 0) exact = k;
      if (v > 0.0 && v <= index::kBoundaryTolerance && v < loose_v) {
        loose_v = v;
        loose = k;
      }
      if (v < nearest_v) {
        nearest_v = v;
        nearest = k;
      }
    }
    long long tested = 0;
    EXPECT_EQ((t.locate_first_hit<Eigen::Dynamic, Eigen::Dynamic>(x, &tested)),
              exact >= 0 ? exact : loose)
        << x.transpose();
    EXPECT_GE(tested, 1);
    EXPECT_EQ((t.least_violated<Eigen::Dynamic, Eigen::Dynamic>(x)), nearest);
  }
}

TEST(RegionTable, CorruptRegionsGetOneLine) {
  const Built b = build_facet_to_facet();
  auto expect_corrupt = [&](std::vector<index::StoredRegion> regions, const std::string& what) {
    auto t = table_of(b.problem, std::move(regions));
    ASSERT_FALSE(t.ok()) << what;
    EXPECT_EQ(t.error().code, index::ErrorCode::kCorrupt) << what;
    EXPECT_EQ(t.error().message.find('\n'), std::string::npos) << t.error().message;
  };
  std::vector<index::StoredRegion> twice = b.data.regions;
  twice.push_back(twice.front());
  expect_corrupt(twice, "two regions share an active set");
  std::vector<index::StoredRegion> box = b.data.regions;
  box[3].lower = index::ParamVector::Zero(3);
  expect_corrupt(box, "a box of the wrong dimension");
  std::vector<index::StoredRegion> facet = b.data.regions;
  facet[5].facets.push_back(1000);
  expect_corrupt(facet, "a facet id beyond the candidate rows");
  std::vector<index::StoredRegion> dependent = b.data.regions;
  dependent[0].active = {0, 1, 2, 3};  // four rows of three variables
  expect_corrupt(dependent, "a dependent active set");
}

}  // namespace
}  // namespace flatmpc
