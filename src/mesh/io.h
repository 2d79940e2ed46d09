// Mesh readers and writers: OBJ, PLY (ASCII, binary little- and big-endian; written
// little-endian or ASCII), OFF.
//
// Readers return a TriMesh (V: #V x 3 double, F: #F x 3 int, 0-based). Polygons with more
// than 3 corners are split into a fan (v0, vi, vi+1). OBJ: `v` and `f` are read, `f` corners
// may be `i`, `i/j`, `i//k` or `i/j/k` (empty j or k, as in `i//`, are accepted), negative
// indices count back from the last vertex defined so far; `vn`, `vt`, `g`, `o`, `s`,
// `usemtl`, `mtllib`, other statements without triangles and comments are ignored; a
// backslash ending a line continues its statement on the next line.
// PLY (ascii, binary_little_endian or binary_big_endian): element `vertex` with scalar
// properties x, y, z of any PLY type and element `face` with an integer list property
// `vertex_indices` or `vertex_index`; other properties and elements are skipped. In ASCII,
// a value of an integer type (also list counts and items) must be a decimal integer within
// the type's range ('1.5' or '300' for a uchar is a ParseError), as binary data is by its type.
// Binary data must end with the last element (trailing blanks or newlines are accepted; any
// other byte is a ParseError: the header's counts would leave part of the file unread).
// OFF: `OFF` (also `COFF`, `NOFF`, `STOFF`... whose extra per-vertex values are ignored),
// optional `#` comments, one vertex or face per line, optional face colours ignored. The
// counts `V F [E]` may follow the keyword on its line, be split over the lines after it, or
// run into it (`OFF490 976 0`). A vertex line of plain `OFF` holds exactly 3 numbers (x y z);
// more is a ParseError.
//
// Every malformed input throws ParseError naming the file, the line (ASCII formats) and what
// was expected against what was found: empty files, garbage, indices 0 or out of range,
// a face that repeats a vertex index, NaN/Inf coordinates, truncated data, lines longer than
// 1 MiB, counts in a header that the file size cannot hold (checked before any allocation).
// A file that cannot be opened, or is not a regular file (a folder, a FIFO: refused at once,
// never waited on), throws IoError. Lines may end in "\n" or "\r\n".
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
// Binary (or ASCII) PLY with per-vertex RGB colours (#V entries, uchar red/green/blue).
void write_ply_vertex_colours(const std::string& path, const Vertices& V, const Faces& F,
                              const std::vector<std::array<unsigned char, 3>>& vertex_colors,
                              bool ascii = false);
// Dispatches on the extension.
void write_mesh(const std::string& path, const Vertices& V, const Faces& F);

}  // namespace lcol
