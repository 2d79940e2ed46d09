// Triangle meshes. Conventions (libigl style):
//   V: #V x 3 double, row i = position of vertex i (any length unit; SCAPE is in metres).
//   F: #F x 3 int, row f = 0-based vertex indices of triangle f, counter-clockwise seen from
//      outside for a consistently oriented closed surface.
// Both are row-major so that a pose can be handed over as one contiguous double[3*#V].
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace lcol {

using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;  // #V x 3
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;        // #F x 3
using Vec3 = Eigen::Vector3d;

struct TriMesh {
  Vertices V;  // #V x 3
  Faces F;     // #F x 3
};

// Throws InvalidArgument unless every index of F is in [0, #V), the three indices of every
// face are distinct and every coordinate of V is finite. `what` names the object in the
// message (e.g. a file name).
void validate_mesh(const Vertices& V, const Faces& F, const std::string& what);

}  // namespace lcol
