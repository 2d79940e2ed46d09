// The MakeHuman default skeleton and its skin weights.
//
// A .mhskel file (JSON) stores no joint positions: each joint is the mean of a list of
// vertices of the MakeHuman *base mesh* (body, helper geometry and joint markers, 19158
// vertices), and each bone names its head joint, its tail joint, its parent and a rotation
// plane (three joint names). Skeleton::from_mhskel evaluates the joints on the given base-mesh
// vertices and orders the bones parent before child.
//
// Bone rest frames (columns x, y, z of Bone::frame, orthonormal, right-handed, in world
// coordinates): y points from head to tail; x is the normal of the bone's rotation plane
// (joints p1, p2, p3: n = (p2 - p1) x (p3 - p2)) made orthogonal to y; z = x cross y. For the
// limbs the plane is the plane of the limb, so x is the hinge axis of elbow, knee and fingers
// (the MakeHuman convention). When the plane is degenerate (|n| tiny or n parallel to y) the
// parent's x axis (or the world x axis at the root) is used instead.
//
// Units are the base mesh's (decimetres; +y up, +z front, +x the body's left).
#pragma once
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

struct Bone {
  std::string name;
  int parent = -1;          // index into Skeleton::bones(), -1 for a root; parent < own index
  Vec3 head = Vec3::Zero(); // rest position of the head joint (the rotation centre)
  Vec3 tail = Vec3::Zero(); // rest position of the tail joint
  Eigen::Matrix3d frame = Eigen::Matrix3d::Identity();  // rest local axes (columns) in world
};

class Skeleton {
 public:
  Skeleton() = default;
  // Parses `path` (.mhskel JSON). `base_vertices` are the base-mesh vertex positions the
  // joint vertex lists refer to (0-based). Throws ParseError on malformed JSON, missing fields,
  // unknown joints or parents, cycles, or vertex indices outside base_vertices; IoError when
  // the file cannot be read.
  static Skeleton from_mhskel(const std::string& path, const Vertices& base_vertices);

  int num_bones() const { return static_cast<int>(bones_.size()); }
  const std::vector<Bone>& bones() const { return bones_; }
  const Bone& bone(int i) const { return bones_[static_cast<size_t>(i)]; }
  // Index of the bone called `name`, or -1.
  int find(const std::string& name) const;
  // Index of the bone called `name`; throws InvalidArgument when there is none.
  int index(const std::string& name) const;
  // True when bone `b` is `ancestor` or lies below it.
  bool is_descendant(int b, int ancestor) const;

 private:
  std::vector<Bone> bones_;
  std::unordered_map<std::string, int> by_name_;
};

// Skin weights in compressed-row form: the influences of vertex v are
// bone[offset[v] .. offset[v+1]) with weight[...] > 0, sorted by bone index, summing to 1.
struct SkinWeights {
  int num_vertices = 0;
  int num_bones = 0;
  std::vector<int> offset;     // num_vertices + 1
  std::vector<int> bone;       // bone indices (into the skeleton)
  std::vector<double> weight;  // same length as bone

  int influences(int v) const { return offset[size_t(v) + 1] - offset[size_t(v)]; }
  // Total weight of vertex v on the bones for which `in_set[bone]` is true.
  double weight_on(int v, const std::vector<bool>& in_set) const;
  // Builds normalised CSR weights from per-vertex (bone, weight) lists; drops weights <= 0,
  // merges duplicates, keeps at most `max_influences` largest (0 = all). Throws
  // InvalidArgument when a vertex ends up with no weight.
  static SkinWeights from_lists(int num_bones,
                                const std::vector<std::vector<std::pair<int, double>>>& lists,
                                int max_influences = 0);
};

// Parses a .mhw file (JSON: {"weights": {bone: [[vertex, weight], ...]}}). Bones not in the
// skeleton are dropped; vertices >= num_vertices (MakeHuman helper geometry) are ignored;
// each vertex's weights are normalised to sum 1. Throws ParseError on malformed JSON, negative
// or non-finite weights, negative or non-integer vertex indices, or a vertex < num_vertices
// without any weight on a skeleton bone.
SkinWeights read_mhw(const std::string& path, const Skeleton& skeleton, int num_vertices);

// The `v x y z` lines of an OBJ file (every vertex, whatever group it belongs to; faces
// ignored). Used for the MakeHuman base mesh, whose helper vertices define joints. Throws
// ParseError on malformed or non-finite coordinates, IoError when unreadable.
Vertices read_obj_vertex_positions(const std::string& path);

}  // namespace lcol
