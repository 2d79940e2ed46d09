// Topological adjacency of a triangle mesh, built with counting sorts (O(#V + #F)).
#include "mesh/adjacency.h"

#include <algorithm>
#include <string>

#include "mesh/errors.h"

namespace lcol {

namespace {

void check_indices(const Faces& F, int num_vertices, const char* what) {
  if (num_vertices < 0) throw InvalidArgument(std::string(what) + ": negative vertex count");
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= num_vertices)
        throw InvalidArgument(std::string(what) + ": face " + std::to_string(f) +
                              " has vertex index " + std::to_string(F(f, k)) + " outside [0, " +
                              std::to_string(num_vertices) + ")");
}

}  // namespace

VertexFaceAdjacency vertex_face_adjacency(const Faces& F, int num_vertices) {
  check_indices(F, num_vertices, "vertex_face_adjacency");
  VertexFaceAdjacency a;
  a.offsets.assign(std::size_t(num_vertices) + 1, 0);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++a.offsets[std::size_t(F(f, k)) + 1];
  for (std::size_t v = 0; v < std::size_t(num_vertices); ++v) a.offsets[v + 1] += a.offsets[v];
  a.faces.resize(std::size_t(3 * F.rows()));
  std::vector<int> cursor(a.offsets.begin(), a.offsets.end() - 1);
  // Faces are visited in ascending order, so each vertex's list comes out sorted. A face
  // that uses a vertex twice (degenerate) is listed once per use.
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) a.faces[std::size_t(cursor[std::size_t(F(f, k))]++)] = int(f);
  return a;
}

std::vector<std::vector<int>> face_neighbours_by_vertex(const Faces& F, int num_vertices) {
  const VertexFaceAdjacency vf = vertex_face_adjacency(F, num_vertices);
  std::vector<std::vector<int>> out(std::size_t(F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    std::vector<int>& n = out[std::size_t(f)];
    for (int k = 0; k < 3; ++k) {
      const int v = F(f, k);
      n.insert(n.end(), vf.faces.begin() + vf.offsets[std::size_t(v)],
               vf.faces.begin() + vf.offsets[std::size_t(v) + 1]);
    }
    std::sort(n.begin(), n.end());
    n.erase(std::unique(n.begin(), n.end()), n.end());
    n.erase(std::lower_bound(n.begin(), n.end(), int(f)));  // f itself is always present
  }
  return out;
}

VertexAdjacency vertex_vertex_adjacency(const Faces& F, int num_vertices) {
  check_indices(F, num_vertices, "vertex_vertex_adjacency");
  // Every triangle edge (a, b) gives b to a and a to b; duplicates (the two triangles of an
  // interior edge) are removed per vertex after a counting sort.
  std::vector<int> count(std::size_t(num_vertices) + 1, 0);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      if (a == b) continue;
      ++count[std::size_t(a) + 1];
      ++count[std::size_t(b) + 1];
    }
  for (std::size_t v = 0; v < std::size_t(num_vertices); ++v) count[v + 1] += count[v];
  std::vector<int> all(std::size_t(count.back()));
  std::vector<int> cursor(count.begin(), count.end() - 1);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      if (a == b) continue;
      all[std::size_t(cursor[std::size_t(a)]++)] = b;
      all[std::size_t(cursor[std::size_t(b)]++)] = a;
    }

  VertexAdjacency adj;
  adj.offsets.assign(std::size_t(num_vertices) + 1, 0);
  adj.vertices.reserve(all.size() / 2 + 1);
  for (std::size_t v = 0; v < std::size_t(num_vertices); ++v) {
    auto b = all.begin() + count[v], e = all.begin() + count[v + 1];
    std::sort(b, e);
    e = std::unique(b, e);
    adj.vertices.insert(adj.vertices.end(), b, e);
    adj.offsets[v + 1] = int(adj.vertices.size());
  }
  return adj;
}

}  // namespace lcol
