// The offline HTML report of a run folder (`lcollision report --run DIR`).
//
// Input: a run folder as `lcollision demo` writes it (every file optional except that the
// folder must exist):
//   run.json          {"name", "mesh", "vertices", "faces", "z0", "stages": {stage: s}, "summary": {...}}
//   model/            stage-1 model (reference.obj, model.json, ...)
//   domains.ply       `lcollision domains` output: reference mesh with vertex colours (Figure 2)
//   evaluate.json     `lcollision evaluate --json`
//   tables.json       {"rows": [{"dataset", "variant", "samples", "mse", "rank", "classify", ...}]}
//   bench_detect.json learned vs exact detection timing (Table 3)
//   resolve/          `lcollision resolve --out`: summary.json, poses.json, <id>_in.obj,
//                     <id>_out.obj, fig4_iterations_time.svg, fig5_energy_change.svg, and of a
//                     `resolve --sequence` run fig_sequence.svg and summary.json "sequence"
//                     (shown when there, never listed as missing)
//   *.active.json     `lcollision active` state files (also ReportOptions::active): the
//                     "Active learning" section (test accuracy and the cascade's exact share
//                     against labels per round, beside ReportOptions::uniform baselines); it
//                     is left out, and not listed as missing, when there is none
// Output (OUT, default RUN/report): index.html, data.js (meshes as base64 Float32/Uint32
// arrays, window.LCOL_DATA), and, when three.js was installed at build time, three.min.js,
// OrbitControls.js and THREE_LICENSE. Every file is written to PATH.tmp and renamed. The
// page works from file:// with no network (classic scripts, no ES modules, no CDN).
//
// The colliding triangles of every shown pose are recomputed with the exact detector
// (SelfCollisionDetector); a certified after-pose shows none.
//
// Errors: the run folder missing -> IoError; a JSON file that does not parse or has the
// wrong shape -> ParseError naming the file (and the line); a malformed mesh -> ParseError
// from the mesh readers.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

struct ReportOptions {
  std::string run;        // run folder
  std::string out;        // output folder; empty: RUN/report
  std::string three_dir;  // the npm package folder of three (node_modules/three); empty or
                          // without build/three.min.js: the page has no 3D viewer
  int max_poses = 8;      // resolved poses shown in the 3D viewer
  // Active-learning state files (DETECTOR.active.json) shown beside RUN/*.active.json.
  std::vector<std::string> active;
  // Uniform baselines for the active-learning plots: "LABELS:FILE", FILE = `lcollision
  // evaluate --json` of a detector trained on LABELS uniformly drawn exact labels, on the same
  // test set as the active runs' --test (InvalidArgument when not of that form).
  std::vector<std::string> uniform;
};

struct ReportSummary {
  std::string index;                   // path of index.html
  std::vector<std::string> found;      // run files used (relative to the run folder)
  std::vector<std::string> missing;    // expected run files that were not there
  bool viewer = false;                 // three.js copied: the 3D views work
  std::string viewer_note;             // why there is no 3D viewer (empty when there is)
  int poses_shown = 0;                 // before/after pairs in the viewer
  int domain_vertices = 0;             // vertices of the domain mesh (0: none)
  std::vector<std::string> warnings;   // e.g. a certified pose in which the detector finds pairs
};

ReportSummary write_report(const ReportOptions& options);

// Where three.js was installed at build time: $LCOL_THREE_DIR if set (as it is, even without
// the files: the report then says it found none there), else
// <folder of the running executable>/third_party/three/node_modules/three (the build tree),
// else an installed program's PREFIX/share/lcollision/three (mesh/share_dir.h), else the
// build folder's path compiled in; the first that holds build/three.min.js. Empty if none does.
std::string bundled_three_dir();

// A PLY mesh with per-vertex colours (ASCII or binary little-endian; vertex properties
// red/green/blue as any integer type 0..255 or float 0..1). `colours` is empty when the
// file has no colour properties. Throws ParseError / IoError like read_ply.
struct ColouredMesh {
  Vertices V;
  Faces F;
  std::vector<std::array<unsigned char, 3>> colours;  // #V or empty
};
ColouredMesh read_ply_coloured(const std::string& path);

// Standard base64 of raw bytes (for the embedded typed arrays).
std::string base64(const void* data, size_t bytes);

}  // namespace lcol
