// Small synthetic meshes for the collision tests (deterministic, seeded).
#pragma once
#include <cmath>
#include <random>

#include "mesh/mesh.h"

namespace lcol::testing {

// n x n grid of unit squares in z = 0 over [0, n]^2, two triangles per square.
inline TriMesh grid(int n) {
  TriMesh m;
  m.V.resize((n + 1) * (n + 1), 3);
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) m.V.row(j * (n + 1) + i) << i, j, 0;
  m.F.resize(2 * n * n, 3);
  int f = 0;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      m.F.row(f++) << a, b, d;
      m.F.row(f++) << a, d, c;
    }
  return m;
}

// Grid folded flat at x = n/2 onto itself: the right half lies exactly on the left half
// (coplanar overlaps, shared edges along the fold), optionally lifted by `lift`.
inline TriMesh folded_grid(int n, double lift) {
  TriMesh m = grid(n);
  for (int v = 0; v < m.V.rows(); ++v) {
    const double x = m.V(v, 0);
    if (x > n / 2.0) m.V.row(v) << n - x + 0.25 * (x - n / 2.0) / (n / 2.0), m.V(v, 1), lift;
  }
  return m;
}

// UV sphere with `rings` x `segments`, closed, consistently oriented (outward).
inline TriMesh uv_sphere(int rings, int segments) {
  TriMesh m;
  const int nv = 2 + (rings - 1) * segments;
  m.V.resize(nv, 3);
  m.V.row(0) << 0, 0, 1;
  m.V.row(nv - 1) << 0, 0, -1;
  for (int r = 1; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const double th = M_PI * r / rings, ph = 2 * M_PI * s / segments;
      m.V.row(1 + (r - 1) * segments + s) << std::sin(th) * std::cos(ph),
          std::sin(th) * std::sin(ph), std::cos(th);
    }
  std::vector<std::array<int, 3>> f;
  auto id = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) f.push_back({0, id(1, s), id(1, s + 1)});
  for (int r = 1; r < rings - 1; ++r)
    for (int s = 0; s < segments; ++s) {
      f.push_back({id(r, s), id(r + 1, s), id(r + 1, s + 1)});
      f.push_back({id(r, s), id(r + 1, s + 1), id(r, s + 1)});
    }
  for (int s = 0; s < segments; ++s) f.push_back({nv - 1, id(rings - 1, s + 1), id(rings - 1, s)});
  m.F.resize(int(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.F.row(int(i)) << f[i][0], f[i][1], f[i][2];
  return m;
}

// Random soup: `nv` random vertices in the unit cube, `nf` triangles on random distinct
// vertex triples (so many pairs share a vertex or an edge).
inline TriMesh random_soup(int nv, int nf, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::uniform_int_distribution<int> pick(0, nv - 1);
  TriMesh m;
  m.V.resize(nv, 3);
  for (int v = 0; v < nv; ++v) m.V.row(v) << u(rng), u(rng), u(rng);
  m.F.resize(nf, 3);
  for (int f = 0; f < nf; ++f) {
    int a = pick(rng), b, c;
    do b = pick(rng); while (b == a);
    do c = pick(rng); while (c == a || c == b);
    m.F.row(f) << a, b, c;
  }
  return m;
}

// Adds uniform noise of amplitude `amp` to every coordinate.
inline void jitter(Vertices& V, double amp, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-amp, amp);
  for (Eigen::Index i = 0; i < V.size(); ++i) V.data()[i] += u(rng);
}

}  // namespace lcol::testing
