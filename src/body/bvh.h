// Biovision hierarchy (.bvh) motion files.
//
// HIERARCHY: ROOT/JOINT blocks with OFFSET, CHANNELS (0..6 of X/Y/Zposition, X/Y/Zrotation in
// any order) and End Site blocks; MOTION: "Frames: N", "Frame Time: T" and N lines of
// num_channels() numbers. Rotations are in degrees; a joint's local rotation is the product of
// its rotation channels in the order listed (e.g. "Zrotation Xrotation Yrotation" gives
// Rz * Rx * Ry, applied to column vectors), about axes of the joint's rest frame, which in a
// BVH file is aligned with the file's world axes.
#pragma once
#include <string>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

enum class BvhChannel { Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation };

struct BvhJoint {
  std::string name;
  int parent = -1;                   // index into BvhMotion::joints, parent < own index
  Vec3 offset = Vec3::Zero();        // from the parent joint, in rest pose
  std::vector<BvhChannel> channels;  // in file order
  int first_channel = 0;             // column of channels[0] in a frame row
  bool has_end_site = false;
  Vec3 end_offset = Vec3::Zero();    // End Site offset when has_end_site
};

struct BvhMotion {
  std::string file;
  std::vector<BvhJoint> joints;  // in file order (parents first)
  int num_channels = 0;
  int num_frames = 0;
  double frame_time = 0;
  std::vector<double> values;  // num_frames x num_channels, row-major

  double value(int frame, int channel) const {
    return values[size_t(frame) * size_t(num_channels) + size_t(channel)];
  }
  // Index of the joint called `name`, or -1.
  int find(const std::string& name) const;
  // Local rotation of `joint` in `frame` (product of its rotation channels, file order).
  Eigen::Matrix3d local_rotation(int frame, int joint) const;
  // Rest-pose joint positions (sum of offsets along the chain), in file units.
  std::vector<Vec3> rest_positions() const;
  // World rotation of every joint in `frame` (product of local rotations from the root).
  std::vector<Eigen::Matrix3d> world_rotations(int frame) const;
};

// Parses a BVH file. Throws ParseError (with the line) on any malformed content: unknown
// keywords or channel names, unbalanced braces, a frame count that disagrees with the data,
// rows with the wrong number of values, non-finite numbers; IoError when unreadable.
BvhMotion read_bvh(const std::string& path);

}  // namespace lcol
