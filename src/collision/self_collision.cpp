// Exact self-collision detection: a bounding-volume hierarchy over surface patches, built
// once per topology, refitted per pose, with exact normal-cone culling of patches.
//
// Culling criterion (Volino & Magnenat-Thalmann 1994, made exact): a patch that is a
// topological disk (connected, edge-manifold, consistently oriented, one boundary loop,
// Euler characteristic 1) cannot intersect itself if, for some axis a,
//   (1) every triangle normal n_t has n_t . a > 0, so the projection along a maps each
//       triangle with positive orientation (a local homeomorphism of the patch), and
//   (2) the projected boundary loop is a simple polygon.
// Then the projection is a degree-one covering of the region the boundary encloses, i.e.
// injective, so no two points of the patch coincide in 3D. (2) is checked as strict
// star-shapedness around the centroid of the projected loop with winding number one.
// Both tests use relative margins far above the rounding error, so a patch is culled only
// when the exact geometry satisfies them; otherwise the patch is simply traversed.
#include "collision/self_collision.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>

#include "collision/penetration.h"
#include "collision/tri_tri.h"
#include "mesh/adjacency.h"
#include "mesh/errors.h"

namespace lcol {

namespace {

constexpr int kLeafSize = 1;

struct Node {
  int begin = 0, end = 0;  // triangle range in the permuted order
  int left = -1;           // first child (the second is `right`), -1 for leaves
  int right = -1;
  int patch = -1;  // index into the boundary-loop table when the patch is a disk
};

inline bool boxes_overlap(const double* a, const double* b) {
  return a[0] <= b[3] && b[0] <= a[3] && a[1] <= b[4] && b[1] <= a[4] && a[2] <= b[5] &&
         b[2] <= a[5];
}

void check_pose(const Vertices& V, int nv, const char* what) {
  if (V.rows() != nv)
    throw TopologyError(std::string(what) + ": pose has " + std::to_string(V.rows()) +
                        " vertices, the detector was built for " + std::to_string(nv));
  const double* p = V.data();
  for (Eigen::Index i = 0; i < V.size(); ++i)
    if (!std::isfinite(p[i]))
      throw InvalidArgument(std::string(what) + ": vertex " + std::to_string(i / 3) +
                            " has a non-finite coordinate");
}

}  // namespace

struct SelfCollisionDetector::Impl {
  Faces F;           // original face list
  Faces Fp;          // faces in hierarchy order
  std::vector<int> perm;  // Fp row r is F row perm[r]
  int nv = 0;
  DetectorOptions options;
  std::vector<Node> nodes;  // preorder: children after parents
  // Boundary loops of disk patches, CSR.
  std::vector<int> loop_offsets{0};
  std::vector<int> loop_vertices;

  void build(const Vertices& ref);
  void classify_patches();

  // Per-pose scratch, one per thread.
  struct Scratch {
    std::vector<double> boxes;    // 6 per node: min xyz, max xyz
    std::vector<double> normals;  // 3 per triangle (hierarchy order), unnormalised
    std::vector<double> scale;    // |e0| |e1| per triangle
    std::vector<double> area;     // 3 per node: sum of normals
    std::vector<std::array<int, 2>> stack;
  };
  void refit(const Vertices& V, Scratch& s) const;
  bool patch_is_flat(int node, const Vertices& V, const Scratch& s) const;
  template <class OnPair>
  void traverse(const Vertices& V, Scratch& s, bool adjacent, DetectorStats& st,
                OnPair&& on_pair) const;
};

// ---------------------------------------------------------------------------------------
// Construction

void SelfCollisionDetector::Impl::build(const Vertices& ref) {
  const int nf = int(F.rows());
  std::vector<Vec3> centroid(nf);
  for (int f = 0; f < nf; ++f)
    centroid[f] = (ref.row(F(f, 0)) + ref.row(F(f, 1)) + ref.row(F(f, 2))).transpose() / 3.0;
  perm.resize(nf);
  std::iota(perm.begin(), perm.end(), 0);
  nodes.clear();
  nodes.reserve(2 * std::max(nf, 1));
  // Top-down median split along the longest axis of the centroids (preorder, explicit stack).
  nodes.push_back(Node{0, nf, -1, -1, -1});
  std::vector<int> todo{0};
  while (!todo.empty()) {
    const int n = todo.back();
    todo.pop_back();
    const int b = nodes[n].begin, e = nodes[n].end;
    if (e - b <= kLeafSize) continue;
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    for (int i = b; i < e; ++i) {
      lo = lo.cwiseMin(centroid[perm[i]]);
      hi = hi.cwiseMax(centroid[perm[i]]);
    }
    int axis;
    (hi - lo).maxCoeff(&axis);
    const int mid = b + (e - b) / 2;
    std::nth_element(perm.begin() + b, perm.begin() + mid, perm.begin() + e, [&](int x, int y) {
      if (centroid[x][axis] != centroid[y][axis]) return centroid[x][axis] < centroid[y][axis];
      return x < y;  // deterministic on ties
    });
    const int l = int(nodes.size());
    nodes.push_back(Node{b, mid, -1, -1, -1});
    const int r = int(nodes.size());
    nodes.push_back(Node{mid, e, -1, -1, -1});
    nodes[n].left = l;
    nodes[n].right = r;
    todo.push_back(r);
    todo.push_back(l);
  }
  Fp.resize(nf, 3);
  for (int r = 0; r < nf; ++r) Fp.row(r) = F.row(perm[r]);
  classify_patches();
}

// Marks the internal nodes whose patch is an oriented topological disk and stores its
// boundary loop (counter-clockwise seen from the normals' side).
void SelfCollisionDetector::Impl::classify_patches() {
  std::unordered_map<long long, int> half;  // directed edge -> count
  std::unordered_map<int, int> next;        // boundary: from -> to
  for (size_t n = 0; n < nodes.size(); ++n) {
    Node& node = nodes[n];
    if (node.left < 0) continue;  // leaves are tested directly
    const int b = node.begin, e = node.end;
    half.clear();
    auto key = [&](int u, int v) { return (long long)u * nv + v; };
    bool ok = true;
    for (int t = b; t < e && ok; ++t)
      for (int k = 0; k < 3; ++k) {
        const int u = Fp(t, k), v = Fp(t, (k + 1) % 3);
        if (u == v) ok = false;
        if (++half[key(u, v)] > 1) ok = false;  // inconsistent orientation or non-manifold
      }
    if (!ok) continue;
    next.clear();
    long long edges = 0;
    std::unordered_map<int, int> verts;
    for (int t = b; t < e && ok; ++t)
      for (int k = 0; k < 3; ++k) {
        const int u = Fp(t, k), v = Fp(t, (k + 1) % 3);
        verts[u];
        const bool interior = half.count(key(v, u)) > 0;
        if (interior) {
          if (u < v) ++edges;
        } else {
          ++edges;
          if (!next.emplace(u, v).second) ok = false;  // two boundary edges leave u: pinch
        }
      }
    if (!ok || next.empty()) continue;
    const long long chi = (long long)verts.size() - edges + (e - b);
    if (chi != 1) continue;
    // One loop through every boundary vertex?
    std::vector<int> loop;
    int start = next.begin()->first, cur = start;
    do {
      loop.push_back(cur);
      auto it = next.find(cur);
      if (it == next.end() || loop.size() > next.size()) {
        ok = false;
        break;
      }
      cur = it->second;
    } while (cur != start);
    if (!ok || loop.size() != next.size()) continue;
    // Edge-connectivity and one fan per vertex: with chi == 1, one boundary loop and a
    // manifold edge structure, a connected patch is a disk. Check connectivity by a flood
    // fill over shared edges; a disconnected patch (e.g. a disk plus a closed piece) fails.
    {
      std::unordered_map<long long, int> edge_tri;
      for (int t = b; t < e; ++t)
        for (int k = 0; k < 3; ++k) edge_tri[key(Fp(t, k), Fp(t, (k + 1) % 3))] = t;
      std::vector<char> seen(e - b, 0);
      std::vector<int> q{b};
      seen[0] = 1;
      size_t cnt = 1;
      while (!q.empty()) {
        const int t = q.back();
        q.pop_back();
        for (int k = 0; k < 3; ++k) {
          auto it = edge_tri.find(key(Fp(t, (k + 1) % 3), Fp(t, k)));
          if (it != edge_tri.end() && !seen[it->second - b]) {
            seen[it->second - b] = 1;
            ++cnt;
            q.push_back(it->second);
          }
        }
      }
      if (cnt != size_t(e - b)) continue;
      // Vertex fans: each vertex's incident triangles must be one edge-connected fan. For a
      // connected, oriented, edge-manifold patch with one simple boundary loop and chi == 1
      // a pinched vertex would need a second boundary loop or raise chi, so none remain.
    }
    node.patch = int(loop_offsets.size()) - 1;
    loop_vertices.insert(loop_vertices.end(), loop.begin(), loop.end());
    loop_offsets.push_back(int(loop_vertices.size()));
  }
}

// ---------------------------------------------------------------------------------------
// Per pose

void SelfCollisionDetector::Impl::refit(const Vertices& V, Scratch& s) const {
  const int nf = int(Fp.rows());
  const int nn = int(nodes.size());
  s.boxes.resize(6 * size_t(nn));
  s.normals.resize(3 * size_t(nf));
  s.scale.resize(nf);
  s.area.resize(3 * size_t(nn));
  const double* X = V.data();
  for (int t = 0; t < nf; ++t) {
    const double* a = X + 3 * Fp(t, 0);
    const double* b = X + 3 * Fp(t, 1);
    const double* c = X + 3 * Fp(t, 2);
    const double e0[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double e1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double* n = &s.normals[3 * size_t(t)];
    n[0] = e0[1] * e1[2] - e0[2] * e1[1];
    n[1] = e0[2] * e1[0] - e0[0] * e1[2];
    n[2] = e0[0] * e1[1] - e0[1] * e1[0];
    s.scale[t] = std::sqrt((e0[0] * e0[0] + e0[1] * e0[1] + e0[2] * e0[2]) *
                           (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]));
  }
  for (int n = nn - 1; n >= 0; --n) {
    const Node& node = nodes[n];
    double* box = &s.boxes[6 * size_t(n)];
    double* ar = &s.area[3 * size_t(n)];
    if (node.left < 0) {
      box[0] = box[1] = box[2] = INFINITY;
      box[3] = box[4] = box[5] = -INFINITY;
      ar[0] = ar[1] = ar[2] = 0;
      for (int t = node.begin; t < node.end; ++t) {
        for (int k = 0; k < 3; ++k) {
          const double* p = X + 3 * Fp(t, k);
          for (int d = 0; d < 3; ++d) {
            box[d] = std::min(box[d], p[d]);
            box[3 + d] = std::max(box[3 + d], p[d]);
          }
        }
        for (int d = 0; d < 3; ++d) ar[d] += s.normals[3 * size_t(t) + d];
      }
    } else {
      const double* bl = &s.boxes[6 * size_t(node.left)];
      const double* br = &s.boxes[6 * size_t(node.right)];
      const double* al = &s.area[3 * size_t(node.left)];
      const double* arr = &s.area[3 * size_t(node.right)];
      for (int d = 0; d < 3; ++d) {
        box[d] = std::min(bl[d], br[d]);
        box[3 + d] = std::max(bl[3 + d], br[3 + d]);
        ar[d] = al[d] + arr[d];
      }
    }
  }
}

bool SelfCollisionDetector::Impl::patch_is_flat(int n, const Vertices& V, const Scratch& s) const {
  const Node& node = nodes[n];
  if (node.patch < 0) return false;
  const double* a = &s.area[3 * size_t(n)];
  const double alen = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  if (!(alen > 0)) return false;
  // (1) every normal strictly on the positive side of a, with a margin far above rounding.
  for (int t = node.begin; t < node.end; ++t) {
    const double* nt = &s.normals[3 * size_t(t)];
    const double dot = nt[0] * a[0] + nt[1] * a[1] + nt[2] * a[2];
    if (!(dot > 1e-12 * s.scale[t] * alen)) return false;
  }
  // (2) projected boundary strictly star-shaped around its centroid, winding once.
  const Vec3 ax(a[0] / alen, a[1] / alen, a[2] / alen);
  Vec3 helper = std::fabs(ax[0]) < 0.6 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
  const Vec3 u = ax.cross(helper).normalized();
  const Vec3 v = ax.cross(u);  // (u, v, ax) right-handed: ccw seen from +ax
  const int lb = loop_offsets[node.patch], le = loop_offsets[node.patch + 1];
  const int m = le - lb;
  thread_local std::vector<double> px, py;
  px.resize(m);
  py.resize(m);
  const Vec3 origin = V.row(loop_vertices[lb]).transpose();
  double cx = 0, cy = 0, extent = 0;
  for (int i = 0; i < m; ++i) {
    const Vec3 d = V.row(loop_vertices[lb + i]).transpose() - origin;
    px[i] = u.dot(d);
    py[i] = v.dot(d);
    cx += px[i];
    cy += py[i];
    extent = std::max(extent, d.cwiseAbs().maxCoeff());
  }
  cx /= m;
  cy /= m;
  double total = 0;
  for (int i = 0; i < m; ++i) {
    const int j = (i + 1 == m) ? 0 : i + 1;
    const double ux = px[i] - cx, uy = py[i] - cy, wx = px[j] - cx, wy = py[j] - cy;
    const double cr = ux * wy - uy * wx;
    const double ru = std::sqrt(ux * ux + uy * uy), rw = std::sqrt(wx * wx + wy * wy);
    if (!(cr > 1e-10 * extent * (ru + rw) + 1e-12 * ru * rw)) return false;
    total += std::atan2(cr, ux * wx + uy * wy);
  }
  return total < 3 * M_PI;  // 2*pi: one turn (each edge contributes in (0, pi))
}

// Visits every pair of triangles (hierarchy order indices) whose boxes overlap and that are
// not inside a culled patch; calls on_pair(s, t, shared) where `shared` is the number of
// common vertices. on_pair returns true to stop the traversal.
template <class OnPair>
void SelfCollisionDetector::Impl::traverse(const Vertices& V, Scratch& s, bool adjacent,
                                           DetectorStats& st, OnPair&& on_pair) const {
  if (nodes.empty()) return;
  auto& stack = s.stack;
  stack.clear();
  // (n, -1) = self test of node n; (a, b) = pair test.
  stack.push_back({0, -1});
  const double* boxes = s.boxes.data();
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    if (b < 0) {
      const Node& na = nodes[a];
      if (na.left < 0) {
        for (int s1 = na.begin; s1 < na.end; ++s1)
          for (int s2 = s1 + 1; s2 < na.end; ++s2) {
            const int sh = shared_vertex_count(Fp, s1, s2);
            if (sh && !adjacent) continue;
            ++st.triangle_tests;
            if (on_pair(s1, s2, sh)) return;
          }
        continue;
      }
      if (options.normal_cone_culling && patch_is_flat(a, V, s)) {
        ++st.culled_patches;
        continue;
      }
      stack.push_back({na.left, -1});
      stack.push_back({na.right, -1});
      stack.push_back({na.left, na.right});
      continue;
    }
    ++st.node_pairs;
    if (!boxes_overlap(boxes + 6 * a, boxes + 6 * b)) continue;
    const Node& na = nodes[a];
    const Node& nb = nodes[b];
    const bool la = na.left < 0, lb = nb.left < 0;
    if (la && lb) {
      for (int s1 = na.begin; s1 < na.end; ++s1)
        for (int s2 = nb.begin; s2 < nb.end; ++s2) {
          const int sh = shared_vertex_count(Fp, s1, s2);
          if (sh && !adjacent) continue;
          ++st.triangle_tests;
          if (on_pair(s1, s2, sh)) return;
        }
      continue;
    }
    // Descend the larger node.
    if (lb || (!la && na.end - na.begin >= nb.end - nb.begin)) {
      stack.push_back({na.left, b});
      stack.push_back({na.right, b});
    } else {
      stack.push_back({a, nb.left});
      stack.push_back({a, nb.right});
    }
  }
}

// ---------------------------------------------------------------------------------------

SelfCollisionDetector::SelfCollisionDetector(const Faces& F, const Vertices& reference,
                                             DetectorOptions options)
    : impl_(std::make_unique<Impl>()) {
  validate_mesh(reference, F, "SelfCollisionDetector reference pose");
  impl_->F = F;
  impl_->nv = int(reference.rows());
  impl_->options = options;
  impl_->build(reference);
}
SelfCollisionDetector::~SelfCollisionDetector() = default;
SelfCollisionDetector::SelfCollisionDetector(SelfCollisionDetector&&) noexcept = default;
SelfCollisionDetector& SelfCollisionDetector::operator=(SelfCollisionDetector&&) noexcept = default;

int SelfCollisionDetector::num_vertices() const { return impl_->nv; }
int SelfCollisionDetector::num_faces() const { return int(impl_->F.rows()); }
const Faces& SelfCollisionDetector::faces() const { return impl_->F; }

namespace {
inline Vec3 row(const Vertices& V, int i) { return V.row(i).transpose(); }

// Exact test of the pair (s, t) of hierarchy-order triangles sharing `shared` vertices.
bool pair_intersects(const Faces& Fp, const Vertices& V, int s, int t, int shared) {
  const int a0 = Fp(s, 0), a1 = Fp(s, 1), a2 = Fp(s, 2);
  const int b0 = Fp(t, 0), b1 = Fp(t, 1), b2 = Fp(t, 2);
  if (shared == 0)
    return triangles_intersect(row(V, a0), row(V, a1), row(V, a2), row(V, b0), row(V, b1),
                               row(V, b2));
  const int A[3] = {a0, a1, a2}, B[3] = {b0, b1, b2};
  if (shared == 1) {
    int i = 0, j = 0;
    for (int x = 0; x < 3; ++x)
      for (int y = 0; y < 3; ++y)
        if (A[x] == B[y]) i = x, j = y;
    return share_vertex_triangles_intersect_elsewhere(
        row(V, A[i]), row(V, A[(i + 1) % 3]), row(V, A[(i + 2) % 3]), row(V, B[(j + 1) % 3]),
        row(V, B[(j + 2) % 3]));
  }
  if (shared == 2) {
    int ca = -1, cb = -1, u = -1, w = -1;
    for (int x = 0; x < 3; ++x) {
      bool in = false;
      for (int y = 0; y < 3; ++y) in |= A[x] == B[y];
      if (!in) ca = A[x];
    }
    for (int y = 0; y < 3; ++y) {
      bool in = false;
      for (int x = 0; x < 3; ++x) in |= A[x] == B[y];
      if (!in) cb = B[y];
    }
    for (int x = 0; x < 3; ++x)
      if (A[x] != ca) (u < 0 ? u : w) = A[x];
    return share_edge_triangles_intersect_elsewhere(row(V, u), row(V, w), row(V, ca), row(V, cb));
  }
  return true;  // two faces on the same three vertices coincide
}

void sort_pairs(std::vector<std::array<int, 2>>& p) {
  std::sort(p.begin(), p.end());
  p.erase(std::unique(p.begin(), p.end()), p.end());
}
}  // namespace

CollisionResult SelfCollisionDetector::detect(const Vertices& V, const CollisionRequest& request,
                                              DetectorStats* stats) const {
  check_pose(V, impl_->nv, "SelfCollisionDetector::detect");
  thread_local Impl::Scratch scratch;
  impl_->refit(V, scratch);
  CollisionResult result;
  DetectorStats st;
  const auto& perm = impl_->perm;
  const Faces& Fp = impl_->Fp;
  impl_->traverse(V, scratch, request.adjacent, st, [&](int s, int t, int shared) {
    if (pair_intersects(Fp, V, s, t, shared)) {
      std::array<int, 2> p{std::min(perm[s], perm[t]), std::max(perm[s], perm[t])};
      (shared ? result.adjacent_pairs : result.pairs).push_back(p);
    }
    return false;
  });
  sort_pairs(result.pairs);
  sort_pairs(result.adjacent_pairs);
  compute_depths_and_energy(V, impl_->F, result, request);
  if (stats) *stats = st;
  return result;
}

bool SelfCollisionDetector::collides(const Vertices& V) const {
  check_pose(V, impl_->nv, "SelfCollisionDetector::collides");
  thread_local Impl::Scratch scratch;
  impl_->refit(V, scratch);
  bool hit = false;
  DetectorStats st;
  const Faces& Fp = impl_->Fp;
  impl_->traverse(V, scratch, false, st, [&](int s, int t, int shared) {
    hit = pair_intersects(Fp, V, s, t, shared);
    return hit;
  });
  return hit;
}

std::vector<CollisionResult> SelfCollisionDetector::detect_many(
    const std::vector<Vertices>& poses, const CollisionRequest& request) const {
  std::vector<CollisionResult> out(poses.size());
  tbb::parallel_for(size_t(0), poses.size(), [&](size_t i) { out[i] = detect(poses[i], request); });
  return out;
}

void compute_depths_and_energy(const Vertices& V, const Faces& F, CollisionResult& result,
                               const CollisionRequest& request) {
  result.depths.clear();
  result.energy = 0;
  result.vertex_energy.setZero(V.rows());
  if (!request.compute_depth) return;
  result.depths.reserve(result.pairs.size());
  for (const auto& [a, b] : result.pairs) {
    const double pd =
        triangle_penetration_depth(row(V, F(a, 0)), row(V, F(a, 1)), row(V, F(a, 2)),
                                   row(V, F(b, 0)), row(V, F(b, 1)), row(V, F(b, 2)));
    result.depths.push_back(pd);
    if (request.compute_energy) {
      const double e = pd * pd / 6.0;
      for (int k = 0; k < 3; ++k) {
        result.vertex_energy[F(a, k)] += e;
        result.vertex_energy[F(b, k)] += e;
      }
    }
  }
  if (request.compute_energy) result.energy = result.vertex_energy.sum();
}

CollisionResult self_collisions(const Vertices& V, const Faces& F, const CollisionRequest& request) {
  SelfCollisionDetector det(F, V);
  return det.detect(V, request);
}

CollisionResult brute_force_self_collisions(const Vertices& V, const Faces& F,
                                            const CollisionRequest& request) {
  validate_mesh(V, F, "brute_force_self_collisions");
  CollisionResult result;
  const int nf = int(F.rows());
  for (int s = 0; s < nf; ++s)
    for (int t = s + 1; t < nf; ++t) {
      const int sh = shared_vertex_count(F, s, t);
      if (sh && !request.adjacent) continue;
      if (pair_intersects(F, V, s, t, sh)) (sh ? result.adjacent_pairs : result.pairs).push_back({s, t});
    }
  compute_depths_and_energy(V, F, result, request);
  return result;
}

}  // namespace lcol
