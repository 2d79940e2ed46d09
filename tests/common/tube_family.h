// Small synthetic mesh families for tests (shared by the test stages; header-only).
#pragma once
#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "mesh/mesh.h"

namespace lcol::test {

// A bendy tube: rings along z, each pose bends and twists it by its own amounts.
struct Family {
  TriMesh rest;
  std::vector<Vertices> poses;
};

// `bend_scale` scales the bending amplitude (1: the embedding tests' family); `squeeze` > 0
// also pinches the middle of the tube, by up to that fraction of the radius (above 1 the
// pinched rings turn inside out, so such poses self-collide).
inline Family tube_family(int n, double bend_scale = 1.0, double squeeze = 0.0) {
  Family f;
  const int rings = 10, seg = 8;
  f.rest.V.resize(rings * seg + 2, 3);
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < seg; ++s) {
      const double a = 2 * M_PI * s / seg;
      f.rest.V.row(r * seg + s) << std::cos(a), std::sin(a), 0.5 * r;
    }
  const int b = rings * seg, t = b + 1;
  f.rest.V.row(b) << 0, 0, -0.4;
  f.rest.V.row(t) << 0, 0, 0.5 * (rings - 1) + 0.4;
  std::vector<Eigen::Vector3i> faces;
  for (int r = 0; r + 1 < rings; ++r)
    for (int s = 0; s < seg; ++s) {
      const int a0 = r * seg + s, a1 = r * seg + (s + 1) % seg;
      faces.emplace_back(a0, a1, a1 + seg);
      faces.emplace_back(a0, a1 + seg, a0 + seg);
    }
  for (int s = 0; s < seg; ++s) {
    faces.emplace_back(b, (s + 1) % seg, s);
    faces.emplace_back(t, (rings - 1) * seg + s, (rings - 1) * seg + (s + 1) % seg);
  }
  f.rest.F.resize(int(faces.size()), 3);
  for (size_t i = 0; i < faces.size(); ++i) f.rest.F.row(int(i)) = faces[i].transpose();
  for (int p = 0; p < n; ++p) {
    const double pinch = squeeze * (0.5 + 0.5 * std::sin(0.9 * p));
    const double bend = bend_scale * 0.6 * std::sin(1.3 * p), twist = 0.8 * std::cos(0.7 * p);
    Vertices V = f.rest.V;
    for (int i = 0; i < V.rows(); ++i) {
      const double z = f.rest.V(i, 2) / 4.5;
      const double dz = (f.rest.V(i, 2) - 2.25) / 0.6;
      const double r = 1.0 - pinch * std::exp(-dz * dz);
      const double a = twist * z, x = r * f.rest.V(i, 0), y = r * f.rest.V(i, 1);
      const double xr = std::cos(a) * x - std::sin(a) * y, yr = std::sin(a) * x + std::cos(a) * y;
      const double ang = bend * z;
      V.row(i) << xr * std::cos(ang) + f.rest.V(i, 2) * std::sin(ang), yr,
          -xr * std::sin(ang) + f.rest.V(i, 2) * std::cos(ang);
    }
    f.poses.push_back(V);
  }
  return f;
}

}  // namespace lcol::test
