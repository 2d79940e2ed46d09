// The only CGAL translation unit of lcol_body: edge-collapse decimation and closest-point
// weight transfer. See decimate.h.
#include "body/decimate.h"

// GCC 12 reports a false -Wmaybe-uninitialized inside Eigen for CGAL's Garland-Heckbert 4x4
// quadrics (a default-constructed Eigen::Matrix4d that CGAL fills before use).
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/Bounded_normal_change_filter.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/GarlandHeckbert_plane_policies.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_cost.h>
#include <CGAL/Surface_mesh_simplification/Policies/Edge_collapse/LindstromTurk_placement.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>
#include <CGAL/boost/graph/helpers.h>

#include <chrono>
#include <map>

#include "mesh/errors.h"

namespace lcol {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
namespace SMS = CGAL::Surface_mesh_simplification;

Mesh to_surface_mesh(const Vertices& V, const Faces& F) {
  validate_mesh(V, F, "decimation input");
  Mesh m;
  std::vector<Mesh::Vertex_index> vi(size_t(V.rows()));
  for (Eigen::Index i = 0; i < V.rows(); ++i) vi[size_t(i)] = m.add_vertex(Point(V(i, 0), V(i, 1), V(i, 2)));
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const auto fd = m.add_face(vi[size_t(F(f, 0))], vi[size_t(F(f, 1))], vi[size_t(F(f, 2))]);
    if (fd == Mesh::null_face())
      throw InvalidArgument("decimation input: triangle " + std::to_string(f) +
                            " makes the mesh non-manifold or is degenerate");
  }
  return m;
}

// Stops when the mesh has `target` vertices left (every collapse removes one).
struct VertexCountStop {
  const Mesh* mesh;
  std::size_t target;
  template <typename F, typename Profile>
  bool operator()(const F&, const Profile&, std::size_t, std::size_t) const {
    return mesh->number_of_vertices() <= target;
  }
};

}  // namespace

DecimatedMesh decimate_mesh(const Vertices& V, const Faces& F, const DecimationOptions& o) {
  if (o.target_vertices < 4) throw InvalidArgument("decimation: target_vertices must be >= 4");
  Mesh m = to_surface_mesh(V, F);
  auto src = m.add_property_map<Mesh::Vertex_index, int>("v:lcol_source", -1).first;
  for (auto v : m.vertices()) src[v] = int(v.idx());

  const auto t0 = std::chrono::steady_clock::now();
  if (std::size_t(o.target_vertices) < m.number_of_vertices()) {
    VertexCountStop stop{&m, std::size_t(o.target_vertices)};
    if (o.garland_heckbert) {
      using GH = SMS::GarlandHeckbert_plane_policies<Mesh, Kernel>;
      GH gh(m);
      SMS::edge_collapse(m, stop,
                         CGAL::parameters::get_cost(gh.get_cost())
                             .get_placement(gh.get_placement())
                             .filter(SMS::Bounded_normal_change_filter<>()));
    } else {
      SMS::edge_collapse(m, stop,
                         CGAL::parameters::get_cost(SMS::LindstromTurk_cost<Mesh>())
                             .get_placement(SMS::LindstromTurk_placement<Mesh>())
                             .filter(SMS::Bounded_normal_change_filter<>()));
    }
  }
  DecimatedMesh out;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Compact (in increasing input-index order, so the numbering is deterministic).
  std::map<std::uint32_t, int> index;
  for (auto v : m.vertices()) index.emplace(std::uint32_t(v.idx()), 0);
  int next = 0;
  for (auto& [k, i] : index) i = next++;
  out.V.resize(next, 3);
  out.source_vertex.assign(size_t(next), -1);
  for (auto v : m.vertices()) {
    const int i = index[std::uint32_t(v.idx())];
    const Point& p = m.point(v);
    out.V.row(i) << p.x(), p.y(), p.z();
    out.source_vertex[size_t(i)] = src[v];
  }
  std::vector<std::array<int, 3>> tris;
  for (auto f : m.faces()) {
    std::array<int, 3> t{};
    int k = 0;
    for (auto v : CGAL::vertices_around_face(m.halfedge(f), m)) {
      if (k == 3) throw InvalidArgument("decimation produced a non-triangle face");
      t[size_t(k++)] = index[std::uint32_t(v.idx())];
    }
    tris.push_back(t);
  }
  out.F.resize(Eigen::Index(tris.size()), 3);
  for (size_t f = 0; f < tris.size(); ++f) out.F.row(Eigen::Index(f)) << tris[f][0], tris[f][1], tris[f][2];
  out.boundary_edges = 0;
  for (auto e : m.edges())
    if (m.is_border(e)) ++out.boundary_edges;

  out.min_triangle_area = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < out.F.rows(); ++f) {
    const Vec3 a = out.V.row(out.F(f, 0)), b = out.V.row(out.F(f, 1)), c = out.V.row(out.F(f, 2));
    out.min_triangle_area = std::min(out.min_triangle_area, 0.5 * (b - a).cross(c - a).norm());
  }
  if (!(out.min_triangle_area > 0))
    throw InvalidArgument("decimation produced a degenerate triangle");
  return out;
}

Vec3 closest_point_barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return Vec3(1, 0, 0);
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return Vec3(0, 1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return Vec3(1 - v, v, 0);
  }
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return Vec3(0, 0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return Vec3(1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return Vec3(0, 1 - w, w);
  }
  const double den = va + vb + vc;
  if (!(den > 0)) return Vec3(1, 0, 0);  // degenerate triangle: its first corner
  const double v = vb / den, w = vc / den;
  return Vec3(1 - v - w, v, w);
}

SkinWeights transfer_weights(const Vertices& V, const Faces& F, const SkinWeights& w,
                             const Vertices& points, const std::vector<int>& source_vertex,
                             int rings, int max_influences) {
  if (w.num_vertices != V.rows())
    throw InvalidArgument("transfer_weights: weights and mesh disagree in vertex count");
  if (!source_vertex.empty() && Eigen::Index(source_vertex.size()) != points.rows())
    throw InvalidArgument("transfer_weights: one source vertex per point expected");
  validate_mesh(V, F, "transfer_weights");
  std::vector<std::vector<std::pair<int, double>>> lists(size_t(points.rows()));
  auto blend = [&](Eigen::Index i, Eigen::Index f, const Vec3& p) {
    const Vec3 l = closest_point_barycentric(p, V.row(F(f, 0)), V.row(F(f, 1)), V.row(F(f, 2)));
    for (int j = 0; j < 3; ++j) {
      if (l[j] <= 0) continue;
      const int c = F(f, j);
      for (int t = w.offset[size_t(c)]; t < w.offset[size_t(c) + 1]; ++t)
        lists[size_t(i)].emplace_back(w.bone[size_t(t)], l[j] * w.weight[size_t(t)]);
    }
  };
  auto dist2 = [&](Eigen::Index f, const Vec3& p) {
    const Vec3 l = closest_point_barycentric(p, V.row(F(f, 0)), V.row(F(f, 1)), V.row(F(f, 2)));
    const Vec3 x = l[0] * V.row(F(f, 0)).transpose() + l[1] * V.row(F(f, 1)).transpose() +
                   l[2] * V.row(F(f, 2)).transpose();
    return (x - p).squaredNorm();
  };

  if (source_vertex.empty()) {
    Mesh m = to_surface_mesh(V, F);
    using Primitive = CGAL::AABB_face_graph_triangle_primitive<Mesh>;
    using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;
    Tree tree(faces(m).first, faces(m).second, m);
    tree.accelerate_distance_queries();
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      const auto hit = tree.closest_point_and_primitive(Point(points(i, 0), points(i, 1), points(i, 2)));
      blend(i, Eigen::Index(hit.second.idx()), points.row(i).transpose());
    }
  } else {
    // Vertex -> incident faces, then a BFS of `rings` rings around each source vertex.
    std::vector<std::vector<int>> vf(size_t(V.rows()));
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int j = 0; j < 3; ++j) vf[size_t(F(f, j))].push_back(int(f));
    std::vector<int> vmark(size_t(V.rows()), -1), fmark(size_t(F.rows()), -1);
    std::vector<int> frontier, nextf, cand;
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      const int s = source_vertex[size_t(i)];
      if (s < 0 || s >= V.rows()) throw InvalidArgument("transfer_weights: source vertex out of range");
      const Vec3 p = points.row(i).transpose();
      frontier.assign(1, s);
      vmark[size_t(s)] = int(i);
      cand.clear();
      for (int r = 0; r < rings && !frontier.empty(); ++r) {
        nextf.clear();
        for (int v : frontier)
          for (int f : vf[size_t(v)]) {
            if (fmark[size_t(f)] != int(i)) {
              fmark[size_t(f)] = int(i);
              cand.push_back(f);
            }
            for (int j = 0; j < 3; ++j) {
              const int u = F(f, j);
              if (vmark[size_t(u)] != int(i)) {
                vmark[size_t(u)] = int(i);
                nextf.push_back(u);
              }
            }
          }
        frontier.swap(nextf);
      }
      int best = cand.front();
      double bd = dist2(best, p);
      for (int f : cand) {
        const double d = dist2(f, p);
        if (d < bd) {
          bd = d;
          best = f;
        }
      }
      blend(i, best, p);
    }
  }
  return SkinWeights::from_lists(w.num_bones, lists, max_influences);
}

}  // namespace lcol
