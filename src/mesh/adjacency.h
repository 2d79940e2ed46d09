// Topological adjacency of a triangle mesh (depends only on F).
#pragma once
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

// Vertex -> incident triangles in CSR form: triangles of vertex v are
// faces[offsets[v] .. offsets[v+1]), sorted ascending.
struct VertexFaceAdjacency {
  std::vector<int> offsets;  // #V + 1
  std::vector<int> faces;    // 3 * #F
};
VertexFaceAdjacency vertex_face_adjacency(const Faces& F, int num_vertices);

// Number of vertex indices triangles a and b have in common (0..3).
inline int shared_vertex_count(const Faces& F, int a, int b) {
  int n = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) n += (F(a, i) == F(b, j));
  return n;
}

// For each triangle, the sorted list of other triangles sharing at least one vertex.
std::vector<std::vector<int>> face_neighbours_by_vertex(const Faces& F, int num_vertices);

// Vertex -> neighbouring vertices (1-ring), each list sorted ascending, CSR form.
struct VertexAdjacency {
  std::vector<int> offsets;  // #V + 1
  std::vector<int> vertices;
};
VertexAdjacency vertex_vertex_adjacency(const Faces& F, int num_vertices);

}  // namespace lcol
