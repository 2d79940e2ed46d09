// Per-vertex deformation gradients of a pose relative to a reference pose, and their exact
// inverse: vertex positions from deformation gradients, factored once per topology.
//
// Conventions: V, reference: #V x 3 double (row-major, mesh.h). A deformation gradient field
// is `Gradients`: #V x 9 double, row i = T_i (3x3) stored row-major (T00 T01 T02 T10 ...).
//
// Fit (Gao et al. 2019, "Sparse data driven mesh deformation"): for vertex i with 1-ring N(i),
//   T_i(p) = argmin_T sum_{j in N(i)} w_ij ||(p_i - p_j) - T (q_i - q_j)||^2 + lambda_i ||T - I||^2
// with q the reference pose and w_ij the cotangent weights of the reference, clamped to at
// least `min_weight_ratio` times their mean (about 13% of raw cotangent weights of real body
// meshes are negative, which makes the 3x3 systems indefinite). lambda_i is a tiny
// regulariser (1e-12 of the trace of the 3x3 system) that keeps flat 1-rings well posed.
// T_i(p) is affine in p, so the reconstruction
//   p = argmin_p sum_i ||T_i(p) - T_i*||_F^2    (translation fixed separately)
// is a sparse linear least-squares problem with the same normal matrix for the x, y and z
// coordinates: it is factored once (sparse Cholesky) and each pose is a back-substitution.
// On the image of the fit it is an exact inverse (round trip to rounding error).
//
// Several connected components (eyes, teeth, garments, a seam split in two): the gradients
// alone would leave each component's translation free. Every component other than the
// largest is joined to it by links, extra ring edges used by the fit and the solve only (no
// triangle, no change to the mesh): from the component's vertex a closest to the largest
// component, to that component's closest vertex b and to b's 1-ring, each weighted like a
// ring edge of the mesh's mean edge length (w = mean cotangent weight x (h / d)^2 for a link
// longer than h). So T_a also records where a sits relative to the body, and the round trip
// stays exact. A connected mesh gets no links (bit-identical to a model without them).
#pragma once
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>

#include "mesh/family.h"
#include "mesh/mesh.h"

namespace lcol {

using Gradients = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;  // #V x 9

struct DeformationOptions {
  double min_weight_ratio = 1e-2;  // cotangent weights clamped to >= this x their mean
  int refinement_steps = 0;  // iterative refinement steps of the solve (round trips are ~1e-12 without)
};

class DeformationModel {
 public:
  // Builds the fit operator and factors the reconstruction once. Throws InvalidArgument for
  // bad indices, non-finite reference geometry, an isolated vertex or a vertex that coincides
  // with its whole 1-ring, naming the vertex. Zero-area triangles of the reference are
  // accepted (a scan's collapsed triangle): they add no cotangent weight, their edges keep
  // the clamped minimum, and the round trip stays exact.
  DeformationModel(const Faces& F, const Vertices& reference, DeformationOptions options = {});
  ~DeformationModel();
  DeformationModel(DeformationModel&&) noexcept;
  DeformationModel& operator=(DeformationModel&&) noexcept;

  // T_i of pose V (#V x 3) relative to the reference. Throws TopologyError on a wrong #V.
  Gradients gradients(const Vertices& V) const;
  // Vertex positions whose gradients are closest to T (#V x 9) in least squares, translated
  // so that their centroid is `centroid` (default: the reference's centroid).
  Vertices reconstruct(const Gradients& T) const;
  Vertices reconstruct(const Gradients& T, const Vec3& centroid) const;

  int num_vertices() const;
  // Links added between connected components (0 for a connected mesh).
  int num_links() const;
  const Faces& faces() const;
  const Vertices& reference() const;
  // The 1-ring graph used by the fit (CSR offsets / neighbours, sorted; the links between
  // components included), for consistent rotations.
  const std::vector<int>& ring_offsets() const;
  const std::vector<int>& ring_neighbours() const;
  // Seconds spent building and factoring (diagnostics, benchmarks).
  double factor_seconds() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The model of a family with pose `ref` as the reference; an InvalidArgument from the
// constructor (an isolated vertex, a collapsed 1-ring, a singular system) is rethrown
// naming the reference's file and the remedy (another --reference pose, or a repaired mesh).
DeformationModel reference_model(const MeshFamily& family, int ref, DeformationOptions options = {});

}  // namespace lcol
