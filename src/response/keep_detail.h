// Keeping an input mesh's own geometry in a collision response (`resolve --keep-detail`).
//
// The response works on codes: its answer decode(Z) lies the embedding error away from the
// input everywhere, also where the response did not move the body. keep_input_detail gives
// the input moved by the response's displacement instead, certified by the exact detector.
//
// With `start` = decode(Z*) and `answer` = decode(Z) (#V x 3, in the input's frame: the same
// centroid translation as the input, e.g. resolve's mesh_before / mesh_after moved there) and
// R = input - start (what the decode misses of the input), the mesh is answer + w R with one
// weight w_v in [0, 1] per vertex:
//   1. w = 1 everywhere: input + answer - start. If the exact detector finds it free, done.
//   2. Else the vertices of the colliding faces are released (w = 0 there), w rising linearly
//      back to 1 over kDetailRamp rings of the mesh's vertex adjacency; checked again. Released
//      vertices stay released; at most `max_rechecks` such rounds.
//   3. If no round is free: the answer itself (w = 0 everywhere), found = false.
// `answer` should be certified (exactly free) for 3 to be a certified fallback; the function
// does not check it.
#pragma once
#include <string>

#include "mesh/adjacency.h"
#include "mesh/mesh.h"
#include "response/exact.h"
#include "response/resolve.h"

namespace lcol {

// A response's decoded start and answer (r.mesh_before / r.mesh_after, #V x 3, reference
// frame) moved into an input's frame by `offset` (the input's centroid minus the
// reference's). The translation rounds the coordinates, so a certified answer is checked
// again where it lands (one exact check): should rounding make it touch itself, both meshes
// stay in the reference frame (placed = false). An uncertified answer is placed unchecked.
struct PlacedResponse {
  Vertices before, after;  // #V x 3
  bool placed = true;      // both are in the input's frame
  int exact_checks = 0;    // 1 when r is certified, else 0
};
PlacedResponse place_in_input_frame(const SelfCollisionDetector& exact, const ResolveResult& r,
                                    const Eigen::RowVector3d& offset);

constexpr int kDetailRamp = 4;  // rings from a released vertex to full detail

struct DetailAnswer {
  Vertices mesh;        // #V x 3: answer + w R
  ExactCheck check;     // of `mesh` when found (colliding = false); empty otherwise
  double detail = 0;    // sum w_v |R_v| / sum |R_v|: the share of the input's detail kept (1: all)
  int exact_checks = 0; // exact detector calls made
  bool found = false;   // a round's mesh was certified (detail 0 if every vertex was released)
};

// Throws InvalidArgument when the three meshes do not have F's vertex count or max_rechecks < 0.
DetailAnswer keep_input_detail(const SelfCollisionDetector& exact, const Faces& F, const Vertices& input,
                               const Vertices& start, const Vertices& answer, int max_rechecks = 10);
// The same with F's vertex adjacency built once by the caller (vertex_vertex_adjacency(F, #V)),
// for many calls on one topology (smooth_corrections).
DetailAnswer keep_input_detail(const SelfCollisionDetector& exact, const Faces& F, const VertexAdjacency& adjacency,
                               const Vertices& input, const Vertices& start, const Vertices& answer,
                               int max_rechecks = 10);

// The whole response of `resolve --input MESH --keep-detail` for a colliding input (#V x 3, in
// its own frame; z_star its code, space.encode(input)). Two answers are tried and the one that
// moves the input less (mean vertex displacement) is kept, the first on a tie:
//   a. the residual response: R = input - decode(Z*) (in the decode's frame) rides along every
//      exact check of the solve (Resolver::solve(z_star, &R)), so what is certified is
//      decode(Z) + R, the input moved by the response's displacement with all its detail
//      (detail 1, by_residual);
//   b. the plain response of decode(Z*), its answer given the input's detail by
//      keep_input_detail (released around what still collides; at most max_rechecks rounds).
// Meshes are moved to the input's frame by the centroid offset (input's minus the
// reference's, place_in_input_frame); should the translation's rounding make b's certified
// decode touch itself, b is its decode in the reference frame (placed = false, detail 0).
struct InputResponse {
  ResolveResult result;   // the response kept (its milliseconds: the whole call's)
  Vertices mesh;          // the answer (#V x 3)
  ExactCheck check;       // of `mesh` (when certified)
  bool certified = false; // `mesh` is exactly free
  double detail = 0;      // sum w|R| / sum |R| (1: all of the input's detail)
  bool by_residual = false;
  bool placed = true;     // `mesh` is in the input's frame
  int exact_checks = 0;   // every exact check made: both responses' and the answers' own
  // result.solver_status, except "free_decode" where b was kept and its decoded start was
  // already free (so b's answer is the input released around its own collisions).
  std::string solver_status;
};
// The caller's contract: `input` collides (a free input is its own answer). anchor
// (optional): both responses' fallback anchor, as Resolver::solve's (`resolve --sequence`).
InputResponse resolve_keeping_detail(const Resolver& resolver, const PoseSpace& space,
                                     const SelfCollisionDetector& exact, const Vertices& input,
                                     const float* z_star, int max_rechecks = 10,
                                     const float* anchor = nullptr);

}  // namespace lcol
