// The only translation unit of the partition layer that includes CGAL.
#include "flatmpc/partition/flat_input_set.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/convex_hull_3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include "flatmpc/index/flatness.hpp"

namespace flatmpc::partition {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Vec3 = std::array<double, 3>;

std::vector<double> linspace(double a, double b, int n) {
  std::vector<double> out(n);
  for (int i = 0; i < n; ++i) out[i] = (n == 1) ? b : a + (b - a) * i / (n - 1);
  return out;
}

// Points of the construction, with round-off snapped away so that the hull
// sees the symmetric, exactly coplanar configuration the formulas describe:
// coordinates below 1e-12 of the scale become 0 and near-duplicates collapse.
std::vector<Vec3> generator_points(const index::Model& m, int s1, int s2) {
  const double r_max = m.Tmax * std::sin(m.eps_max);
  const double rim_z = m.Tmax * std::cos(m.eps_max) - m.g;
  const std::vector<double> angles = linspace(0.0, 2.0 * std::numbers::pi, s1);
  const std::vector<double> radii = linspace(0.0, r_max, s2);
  std::vector<Vec3> pts;
  pts.push_back({0.0, 0.0, -m.g});
  for (double a : angles) pts.push_back({r_max * std::cos(a), r_max * std::sin(a), rim_z});
  for (double rho : radii) {
    const double z = std::sqrt(std::max(0.0, m.Tmax * m.Tmax - rho * rho)) - m.g;
    for (double a : angles) pts.push_back({rho * std::cos(a), rho * std::sin(a), z});
  }
  const double snap = 1e-12 * m.Tmax, same = 1e-10 * m.Tmax;
  for (Vec3& p : pts) {
    for (double& c : p) {
      if (std::abs(c) < snap) c = 0.0;
    }
  }
  std::vector<Vec3> unique;
  for (const Vec3& p : pts) {
    const bool dup = std::any_of(unique.begin(), unique.end(), [&](const Vec3& q) {
      return std::abs(p[0] - q[0]) <= same && std::abs(p[1] - q[1]) <= same &&
             std::abs(p[2] - q[2]) <= same;
    });
    if (!dup) unique.push_back(p);
  }
  return unique;
}

struct Facet {
  Vec3 normal;  // outward, unit
  double offset;
  std::vector<int> vertices;  // hull vertex indices
};

// The convex hull of the generator points (CGAL), its vertices in the
// mesh's order; false when the points span no 3-D hull.
bool hull_of(const std::vector<Vec3>& pts, Mesh* mesh, std::vector<Vec3>* hull_pts) {
  std::vector<Point> cgal_pts;
  for (const Vec3& p : pts) cgal_pts.emplace_back(p[0], p[1], p[2]);
  CGAL::convex_hull_3(cgal_pts.begin(), cgal_pts.end(), *mesh);
  if (mesh->number_of_faces() < 4) return false;
  for (Mesh::Vertex_index v : mesh->vertices()) {
    const Point& p = mesh->point(v);
    hull_pts->push_back({p.x(), p.y(), p.z()});
  }
  return true;
}

// The hull's triangles grouped by outward normal (in a convex polytope two
// faces with the same normal lie on the same facet), each facet's offset
// the largest n.p over its vertices (every vertex holds the row exactly or
// with slack), sorted by normal.
std::vector<Facet> facets_of(const Mesh& mesh, const std::vector<Vec3>& hull_pts) {
  std::vector<Facet> facets;
  constexpr double kSameNormal = 1e-9;
  for (Mesh::Face_index f : mesh.faces()) {
    std::vector<int> idx;
    for (Mesh::Vertex_index v : CGAL::vertices_around_face(mesh.halfedge(f), mesh)) {
      idx.push_back(static_cast<int>(v.idx()));
    }
    const Vec3 &p = hull_pts[idx[0]], &q = hull_pts[idx[1]], &r = hull_pts[idx[2]];
    const Vec3 a{q[0] - p[0], q[1] - p[1], q[2] - p[2]}, b{r[0] - p[0], r[1] - p[1], r[2] - p[2]};
    Vec3 n{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (double& c : n) c /= len;
    auto it = std::find_if(facets.begin(), facets.end(), [&](const Facet& g) {
      return std::abs(g.normal[0] - n[0]) < kSameNormal &&
             std::abs(g.normal[1] - n[1]) < kSameNormal &&
             std::abs(g.normal[2] - n[2]) < kSameNormal;
    });
    if (it == facets.end()) {
      facets.push_back({n, 0.0, {}});
      it = facets.end() - 1;
    }
    for (int i : idx) {
      if (std::find(it->vertices.begin(), it->vertices.end(), i) == it->vertices.end()) {
        it->vertices.push_back(i);
      }
    }
  }
  for (Facet& g : facets) {
    g.offset = -INFINITY;
    for (int i : g.vertices) {
      const Vec3& p = hull_pts[i];
      g.offset = std::max(g.offset, g.normal[0] * p[0] + g.normal[1] * p[1] + g.normal[2] * p[2]);
    }
    for (double& c : g.normal) c = (std::abs(c) < 1e-15) ? 0.0 : c;
  }
  std::sort(facets.begin(), facets.end(), [](const Facet& a, const Facet& b) {
    return std::tie(a.normal[2], a.normal[0], a.normal[1]) <
           std::tie(b.normal[2], b.normal[0], b.normal[1]);
  });
  return facets;
}

// The polytope's vertices: hull points on at least three distinct facets,
// sorted.
std::vector<Vec3> vertices_of(const std::vector<Facet>& facets, const std::vector<Vec3>& hull_pts) {
  std::vector<Vec3> vertices;
  for (int i = 0; i < static_cast<int>(hull_pts.size()); ++i) {
    int count = 0;
    for (const Facet& g : facets) {
      count += std::count(g.vertices.begin(), g.vertices.end(), i) > 0;
    }
    if (count >= 3) vertices.push_back(hull_pts[i]);
  }
  std::sort(vertices.begin(), vertices.end(), [](const Vec3& a, const Vec3& b) {
    return std::tie(a[2], a[0], a[1]) < std::tie(b[2], b[0], b[1]);
  });
  return vertices;
}

index::FlatInputSet assemble(int s1, int s2, const std::vector<Vec3>& vertices,
                             const std::vector<Facet>& facets) {
  index::FlatInputSet out;
  out.s1 = s1;
  out.s2 = s2;
  out.vertices.resize(static_cast<Eigen::Index>(vertices.size()), index::kInputDim);
  for (size_t i = 0; i < vertices.size(); ++i) {
    out.vertices.row(static_cast<Eigen::Index>(i)) << vertices[i][0], vertices[i][1],
        vertices[i][2];
  }
  out.facets.H.resize(static_cast<Eigen::Index>(facets.size()), index::kInputDim);
  out.facets.h.resize(static_cast<Eigen::Index>(facets.size()));
  for (size_t i = 0; i < facets.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    out.facets.H.row(r) << facets[i].normal[0], facets[i].normal[1], facets[i].normal[2];
    out.facets.h(r) = facets[i].offset;
  }
  return out;
}

}  // namespace

index::Result<index::FlatInputSet> build_flat_input_set(const index::Model& model, int s1, int s2) {
  using index::ErrorCode;
  using index::make_error;
  if (s1 < 4)
    return make_error(ErrorCode::kBadConfig,
                      "flat_input_set.s1: must be >= 4 (three distinct angles)");
  if (s2 < 2) return make_error(ErrorCode::kBadConfig, "flat_input_set.s2: must be >= 2");
  if (s1 > 1000 || s2 > 1000)
    return make_error(ErrorCode::kBadConfig, "flat_input_set: s1 and s2 must be <= 1000");

  Mesh mesh;
  std::vector<Vec3> hull_pts;
  if (!hull_of(generator_points(model, s1, s2), &mesh, &hull_pts))
    return make_error(ErrorCode::kBadConfig, "flat_input_set: the points span no 3-D hull");
  const std::vector<Facet> facets = facets_of(mesh, hull_pts);
  index::FlatInputSet out = assemble(s1, s2, vertices_of(facets, hull_pts), facets);
  for (Eigen::Index i = 0; i < out.vertices.rows(); ++i) {
    const index::InputVector v = out.vertices.row(i).transpose();
    if (!index::in_yaw_free_set(v, model, kFlatSetTolerance)) {
      return make_error(ErrorCode::kBadConfig, "flat_input_set: vertex (" + std::to_string(v(0)) +
                                                   ", " + std::to_string(v(1)) + ", " +
                                                   std::to_string(v(2)) +
                                                   ") of S_v lies outside V*");
    }
  }
  return out;
}

}  // namespace flatmpc::partition
