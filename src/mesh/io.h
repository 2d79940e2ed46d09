// Mesh readers and writers: OBJ, PLY (ASCII and binary little-endian), OFF.
//
// Readers return a TriMesh (V: #V x 3 double, F: #F x 3 int, 0-based). Polygons with more
// than 3 corners are split into a fan (v0, vi, vi+1). OBJ: `v` and `f` are read, `f` corners
// may be `i`, `i/j`, `i//k` or `i/j/k`, negative indices count back from the last vertex
// defined so far; `vn`, `vt`, `g`, `o`, `s`, `usemtl`, `mtllib` and comments are ignored.
// PLY: element `vertex` with float/double properties x, y, z (other properties skipped) and
// element `face` with a list property `vertex_indices` or `vertex_index`.
//
// Every malformed input throws ParseError naming the file, the line (ASCII formats) and what
// was expected against what was found: empty files, garbage, indices 0 or out of range,
// NaN/Inf coordinates, truncated data, lines longer than 1 MiB, counts in a header that the
// file size cannot hold (checked before any allocation). A file that cannot be opened
// throws IoError.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

TriMesh read_obj(const std::string& path);
TriMesh read_ply(const std::string& path);
TriMesh read_off(const std::string& path);
// Dispatches on the extension (.obj, .ply, .off, case-insensitive); otherwise ParseError.
TriMesh read_mesh(const std::string& path);

// Writers. They write to PATH.tmp and rename, so a reader never sees a half-written file.
// Coordinates are written with 17 significant digits (exact round trip).
void write_obj(const std::string& path, const Vertices& V, const Faces& F);
void write_off(const std::string& path, const Vertices& V, const Faces& F);
// Binary little-endian PLY unless `ascii`. If `face_colors` is not empty it must have #F
// entries (RGB 0..255), written as face properties red, green, blue (uchar).
void write_ply(const std::string& path, const Vertices& V, const Faces& F,
               const std::vector<std::array<unsigned char, 3>>& face_colors = {},
               bool ascii = false);
// Dispatches on the extension.
void write_mesh(const std::string& path, const Vertices& V, const Faces& F);

}  // namespace lcol
