// Mesh families: many poses of one topology (same #V, same face list).
#pragma once
#include <string>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

struct MeshFamily {
  Faces F;                          // #F x 3, shared by every pose
  std::vector<Vertices> poses;      // N poses, each #V x 3
  std::vector<std::string> files;   // N source paths, same order as poses
  int num_vertices() const { return poses.empty() ? 0 : int(poses[0].rows()); }
};

// Lists the mesh files (.obj, .ply, .off) of a folder in natural order ("2.obj" before
// "10.obj", "mesh_0002" before "mesh_0010"); subfolders are not listed. Throws IoError if the
// folder cannot be read or an entry named as a mesh is neither a folder nor a regular file (a
// FIFO, a dangling link: refused rather than silently left out), and Error if it holds no
// mesh file.
std::vector<std::string> list_mesh_files(const std::string& folder);

// Loads every file; the first file's face list is the family's. Throws TopologyError naming
// the first file whose vertex count or face list differs from the first file's (and the
// first differing face), ParseError/IoError from the readers. Files are parsed in parallel.
MeshFamily load_family(const std::vector<std::string>& files);
// A folder (all its mesh files, natural order) or a single mesh file.
MeshFamily load_family(const std::string& folder_or_file);
// The files load_family(folder_or_file) reads, in its order (IoError when neither exists).
std::vector<std::string> family_file_list(const std::string& folder_or_file);

// A mark of the family's contents: FNV-1a 64 (mesh/hash.h; 16 hex digits) over, for each
// file in the given order, its file name (without the folder), its size and its bytes. Any
// change to a file, a file added, removed or renamed changes it; moving the folder does not.
// It hashes bytes, not geometry (an edit of a comment changes it too). Throws IoError naming
// the file when one cannot be read. Used by train-embedding's report ("family_hash") and by
// the demo to tell that a family changed since its stage 1 was trained.
std::string family_files_hash(const std::vector<std::string>& files);

// Empty if `m` has the topology of `ref` (the same vertex count and face list), otherwise a
// one-line reason naming `file`, the first differing face and `ref_file`.
std::string topology_mismatch(const TriMesh& m, const TriMesh& ref, const std::string& file,
                              const std::string& ref_file);

// Index of the pose read from `file` (the same path, or the same file name): the family's
// reference pose chosen by a `--reference FILE` option; an empty `file` means pose 0.
// Throws InvalidArgument naming the file when no pose matches.
int reference_pose(const MeshFamily& family, const std::string& file);

}  // namespace lcol
