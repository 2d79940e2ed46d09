#include "response/keep_detail.h"

#include <chrono>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "mesh/adjacency.h"
#include "mesh/errors.h"
#include "nn/pose_space.h"

namespace lcol {

namespace {
// sum_v w_v |R_v| / sum_v |R_v|: the share of the input's detail kept (1 when it has none).
double share_kept(const Eigen::VectorXd& w, const Vertices& R) {
  const Eigen::VectorXd r = R.rowwise().norm();
  const double total = r.sum();
  return total > 0 ? w.dot(r) / total : 1.0;
}
}  // namespace

DetailAnswer keep_input_detail(const SelfCollisionDetector& exact, const Faces& F, const Vertices& input,
                               const Vertices& start, const Vertices& answer, int max_rechecks) {
  // The sizes and max_rechecks are checked by the overload; the faces before the adjacency.
  const int n = int(answer.rows());
  if (F.size() > 0 && F.maxCoeff() >= n)
    throw InvalidArgument("keep_input_detail: the faces name vertex " + std::to_string(F.maxCoeff()) + " of " +
                          std::to_string(n));
  return keep_input_detail(exact, F, vertex_vertex_adjacency(F, n), input, start, answer, max_rechecks);
}

DetailAnswer keep_input_detail(const SelfCollisionDetector& exact, const Faces& F, const VertexAdjacency& adj,
                               const Vertices& input, const Vertices& start, const Vertices& answer,
                               int max_rechecks) {
  const int n = int(answer.rows());
  if (input.rows() != n || start.rows() != n || adj.offsets.size() != size_t(n) + 1)
    throw InvalidArgument("keep_input_detail: input, start, answer and the adjacency have " +
                          std::to_string(input.rows()) + ", " + std::to_string(start.rows()) + ", " +
                          std::to_string(n) + " and " + std::to_string(int(adj.offsets.size()) - 1) +
                          " vertices, expected one count");
  if (max_rechecks < 0) throw InvalidArgument("keep_input_detail: max_rechecks must be >= 0");
  const Vertices R = input - start;
  std::vector<int> hops(size_t(n), kDetailRamp);  // rings from the released vertices, capped
  Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
  DetailAnswer d;
  for (int round = 0; round <= max_rechecks; ++round) {
    Vertices m = answer + w.asDiagonal() * R;
    ExactCheck c = exact_check(exact, m);
    ++d.exact_checks;
    if (!c.colliding) {
      d.mesh = std::move(m);
      d.check = std::move(c);
      d.detail = share_kept(w, R);
      d.found = true;
      return d;
    }
    // Release the colliding faces' vertices (0 rings), then spread the ramp breadth first.
    std::vector<int> frontier;
    for (const int f : c.faces)
      for (int j = 0; j < 3; ++j) {
        const int v = F(f, j);
        if (hops[size_t(v)] != 0) hops[size_t(v)] = 0, frontier.push_back(v);
      }
    for (int ring = 1; ring < kDetailRamp && !frontier.empty(); ++ring) {
      std::vector<int> next;
      for (const int v : frontier)
        for (int e = adj.offsets[size_t(v)]; e < adj.offsets[size_t(v) + 1]; ++e) {
          const int u = adj.vertices[size_t(e)];
          if (hops[size_t(u)] > ring) hops[size_t(u)] = ring, next.push_back(u);
        }
      frontier = std::move(next);
    }
    for (int v = 0; v < n; ++v) w[v] = double(hops[size_t(v)]) / kDetailRamp;
  }
  d.mesh = answer;
  d.detail = 0;
  return d;
}

PlacedResponse place_in_input_frame(const SelfCollisionDetector& exact, const ResolveResult& r,
                                    const Eigen::RowVector3d& offset) {
  PlacedResponse p;
  p.before = r.mesh_before;
  p.after = r.mesh_after;
  p.before.rowwise() += offset;
  p.after.rowwise() += offset;
  if (r.certified) {
    p.exact_checks = 1;
    if (exact_collides(exact, p.after)) {
      p.placed = false;
      p.before = r.mesh_before;
      p.after = r.mesh_after;
    }
  }
  return p;
}

InputResponse resolve_keeping_detail(const Resolver& resolver, const PoseSpace& space,
                                     const SelfCollisionDetector& exact, const Vertices& input,
                                     const float* z_star, int max_rechecks, const float* anchor) {
  const Eigen::Index nv = space.reference().rows();
  if (input.rows() != nv)
    throw InvalidArgument("resolve_keeping_detail: the input has " + std::to_string(input.rows()) +
                          " vertices, expected " + std::to_string(nv));
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::RowVector3d offset = input.colwise().mean() - space.reference().colwise().mean();
  Vertices R = input;
  R.rowwise() -= offset;
  R -= space.decode_one(z_star);

  // a. The residual response.
  std::optional<InputResponse> a;
  ResolveResult ra = resolver.solve(z_star, &R, anchor);
  int checks = ra.exact_checks;
  if (ra.certified) {
    Vertices m = ra.mesh_after;
    m.rowwise() += offset;
    ExactCheck c = exact_check(exact, m);
    ++checks;
    if (!c.colliding) {
      a.emplace();
      a->mesh = std::move(m);
      a->check = std::move(c);
      a->certified = true;
      a->detail = 1;
      a->by_residual = true;
      a->result = std::move(ra);
    }
  }

  // b. The plain response, the input's detail released where it still collides.
  InputResponse b;
  b.result = resolver.solve(z_star, nullptr, anchor);
  checks += b.result.exact_checks;
  const PlacedResponse pl = place_in_input_frame(exact, b.result, offset);
  checks += pl.exact_checks;
  b.placed = pl.placed;
  if (!b.placed) {
    b.mesh = pl.after;
    b.certified = true;
    b.check.energy = b.result.energy_after, b.check.pairs = b.result.pairs_after;
  } else {
    const DetailAnswer d = keep_input_detail(exact, space.faces(), input, pl.before, pl.after, max_rechecks);
    checks += d.exact_checks;
    b.mesh = d.mesh;
    b.detail = d.detail;
    b.certified = d.found || b.result.certified;
    if (d.found) b.check = d.check;
  }

  const bool take_a =
      a && (!b.certified || mean_displacement(a->mesh, input) <= mean_displacement(b.mesh, input));
  InputResponse out = take_a ? std::move(*a) : std::move(b);
  out.exact_checks = checks;
  out.solver_status = !out.by_residual && out.placed && out.result.solver_status == "free_start"
                          ? "free_decode"
                          : out.result.solver_status;
  out.result.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace lcol
