// Exact self-collision detection: a bounding-volume hierarchy over surface patches, built
// once per topology, refitted per pose, with exact normal-cone culling of patches and of
// adjacent patch pairs.
//
// Hierarchy (build, reference pose). Bottom-up clustering of edge-adjacent triangles in
// matching rounds (like multilevel graph coarsening): in each round every pair of clusters
// sharing an edge gets a cost = compactness (perimeter^2 / (4 pi area)) + 4 (1 - min_t n_t.a)
// (a = merged mean normal) + penalties when the merged normal cone exceeds ~75 degrees or
// when the shared boundary is not one arc (V - E of the shared part != 1, i.e. the union of
// two disks would not be a disk); clusters are then matched greedily by ascending cost
// (ties by index), each matched pair becoming an internal node. A round roughly halves the
// cluster count, so the depth stays O(log F) (samba: depth 16). Clusters that are not
// edge-connected (components, soups) are joined by a top-down median split of centroids.
// Nodes keep contiguous triangle ranges in a permuted order, preorder layout.
//
// Culling criterion (Volino & Magnenat-Thalmann 1994, made exact): a patch that is a
// topological disk cannot intersect itself if, for some axis a,
//   (1) every triangle normal n_t has n_t . a > 0, so the projection along a maps each
//       triangle with positive orientation, and
//   (2) the projected boundary loop is a simple polygon.
// Then for every regular value the number of preimages equals the winding number of the
// boundary (0 or 1), so the projection is injective and no two points of the patch coincide
// in 3D (touching included; adjacent triangles meet only in their shared vertices/edges).
// (1) is checked directly for the axis S = sum of the patch's raw triangle normals (node
// sums refitted bottom-up by additions only): every raw normal n' must have
// n'.S > |S|_1 (kConeMargin |n'|_1 + slack), slack = kNormalSlack * (|e0|^2 + |e1|^2) / 2
// bounding the rounding of n' (1-norms bound the 2-norms from above: no square root per
// triangle; only nodes the traversal reaches are checked, stopping at the first failure).
// (2) is first checked as strict star-shapedness around a centre (an interior vertex of the
// patch chosen at build time for the best reference-pose margin, else the loop centroid;
// winding one = exactly one edge crossing the horizontal line through the centre
// upwards; no atan2), and when that fails (most loops: jagged triangle boundaries are rarely
// star-shaped) by certifying every pair of non-adjacent edges with overlapping boxes disjoint
// and consecutive edges non-overlapping; candidate pairs come from slab bitmasks (prefix ORs
// over a 32 x 32 grid of the loop's box, no sorting), see polygon_is_simple. All sign decisions use
// relative margins far above the rounding error, so a patch is culled only when the exact
// geometry satisfies (1) and (2); otherwise it is simply traversed.
//
// Disk patches: internal nodes (>= kMinPatch triangles) whose triangles form an oriented,
// edge-manifold, edge-connected patch with one boundary loop and Euler characteristic 1;
// their loops are stored at build time. (A pinched closed piece would keep chi = 1 but its
// normals sum to zero, so (1) rejects it.)
//
// Adjacent pairs: pair(left, right) of a non-culled node descends along the seam where the
// children share vertices; those node pairs always overlap and only depend on topology and
// the descent rule, so they are enumerated at build time as records (with their sub-pair
// records). When the union of a record's two nodes is a disk (>= kMinUnion triangles, with
// normals in a half-space on the reference pose) its loop is stored, and the pair is skipped
// when the union passes (1) and (2) for the axis of the union's normal sum. A record whose
// descent reaches only sub-records down to pairs of single triangles ("pure") yields only
// vertex-sharing triangle pairs, so without request.adjacent it is not visited at all.
//
// With normal_cone_culling off the detector is a plain box hierarchy (no cones, records or
// loops). Results are identical either way, and identical to brute force.
#include "collision/self_collision.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include "collision/penetration.h"
#include "collision/tri_tri.h"
#include "mesh/adjacency.h"
#include "mesh/errors.h"

namespace lcol {

namespace {

constexpr int kMinPatch = 3;  // smallest patch given a loop
constexpr int kMinUnion = 8;  // smallest adjacent pair union given a loop
// Merge cost weights of the bottom-up clustering.
constexpr double kFlatWeight = 4.0;
constexpr double kConePenalty = 10.0;
constexpr double kDiskPenalty = 20.0;

struct Node {
  int begin = 0, end = 0;  // triangle range in the permuted order
  int left = -1;           // first child (the second is `right`), -1 for leaves
  int right = -1;
  int patch = -1;  // index into the boundary-loop table when the patch is a disk
};

void check_pose(const Vertices& V, int nv, const char* what) {
  if (V.rows() != nv)
    throw TopologyError(std::string(what) + ": pose has " + std::to_string(V.rows()) +
                        " vertices, the detector was built for " + std::to_string(nv));
  // Branch-free scan of the exponent bits (all ones: infinity or NaN), then the first culprit.
  const double* p = V.data();
  const Eigen::Index n = V.size();
  std::uint64_t nonfinite = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    std::uint64_t b;
    std::memcpy(&b, p + i, sizeof b);
    nonfinite |= (b & 0x7ff0000000000000ull) == 0x7ff0000000000000ull;
  }
  if (!nonfinite) return;
  for (Eigen::Index i = 0; i < n; ++i)
    if (!std::isfinite(p[i]))
      throw InvalidArgument(std::string(what) + ": vertex " + std::to_string(i / 3) +
                            " has a non-finite coordinate");
}

// A pair of nodes that share at least one vertex, as reached by the descent of the sibling
// pair (left, right) of some node. Such pairs always overlap (the shared vertex lies in both
// boxes), so the set of them depends on topology only and is enumerated at build time.
struct AdjPair {
  int a = -1, b = -1;
  int loop = -1;            // boundary loop of a u b when it is a disk worth testing, else -1
  int child[2] = {-1, -1};  // records of the two sub-pairs of the descent; -1: share no vertex
  // Every triangle pair the descent of this record reaches shares a vertex (all its sub-pairs
  // are records down to leaf pairs): nothing to do unless adjacent pairs are requested.
  bool pure = false;
  unsigned char child_pure = 0;  // bit i: record child[i] is pure
};

// Per-pose normal data. The raw (unnormalised) normal n' of a triangle is computed with an
// error |n' - n| <= slack (see kNormalSlack); a node keeps the sum S of its triangles' raw
// normals. A patch (or union) passes (1) for the axis S when every triangle satisfies
//   n'.S > |S|_1 (kConeMargin |n'|_1 + slack):
// the rounding of the dot product (a few ulps of |n'|_1 |S|_1) and the normal's error (at
// most slack |S|_2 <= slack |S|_1) are covered, so the exact n.S > 0 with a relative margin
// of ~kConeMargin, far above the error of the projection axis computed from S.
struct Nsum {
  double s[3];
};
struct TriN {
  double n[3], slack;
};
// Per-pose box of a node (kept apart from the normals: the traversal only reads boxes).
struct Box {
  double lo[3], hi[3];
};

inline bool boxes_overlap(const Box& a, const Box& b) {
  return a.lo[0] <= b.hi[0] && b.lo[0] <= a.hi[0] && a.lo[1] <= b.hi[1] && b.lo[1] <= a.hi[1] &&
         a.lo[2] <= b.hi[2] && b.lo[2] <= a.hi[2];
}

// Cone margins. A triangle's computed normal differs from the exact one by at most a few
// ulps of |e0||e1|; kNormalSlack * |e0||e1| bounds the difference (with a factor of ~90 over
// the worst case). kConeMargin is the cosine between a normal and the axis that must stay
// above zero (relative to |n'| |S|); the rounding of the axis (~1e-16) is far below it.
constexpr double kNormalSlack = 1e-14;
constexpr double kConeMargin = 1e-9;

}  // namespace

struct SelfCollisionDetector::Impl {
  Faces F;           // original face list
  Faces Fp;          // faces in hierarchy order
  std::vector<int> perm;  // Fp row r is F row perm[r]
  int nv = 0;
  DetectorOptions options;
  std::vector<Node> nodes;  // preorder: children after parents
  // Boundary loops of disk patches and of adjacent pair unions, CSR.
  std::vector<int> loop_offsets{0};
  std::vector<int> loop_vertices;
  std::vector<int> loop_center;  // per loop: mesh vertex used as the star centre, -1: centroid
  int max_loop = 0;
  std::vector<AdjPair> adj;    // adjacent pair records
  std::vector<int> node_adj;   // per node: record of (left, right), -1 if they share no vertex
  std::vector<char> node_pure;  // per node: that record is pure (see AdjPair::pure)

  void build(const Vertices& ref);

  // Build-time helpers (topology of hierarchy-order triangle ranges).
  struct Topo {
    std::vector<int> twin;         // half-edge 3p+k -> opposite half-edge, -1 on a border
    std::vector<char> irregular;   // degenerate, duplicated or non-manifold half-edge
    std::vector<int> vstamp, vnext, tstamp;
    int stamp = 0;
    VertexFaceAdjacency vf;        // of Fp
    std::vector<Vec3> refn;        // reference normals of Fp rows (unnormalised)
    const Vertices* ref = nullptr;  // reference pose
    std::vector<int> loop, shared, tmp;
  };
  bool disk_loop(int b1, int e1, int b2, int e2, Topo& tp) const;
  int store_loop(const std::vector<int>& loop, int b1, int e1, int b2, int e2, Topo& tp);
  void classify_patches(const Vertices& ref);
  int make_record(int a, int b, std::vector<int> shared, Topo& tp, bool top = false);

  // Per-pose scratch, one per thread.
  struct Scratch {
    std::vector<Box> box;
    std::vector<Nsum> nsum;    // per node: sum of its raw triangle normals
    std::vector<TriN> tri;     // per hierarchy-order triangle: raw normal and its error bound
    std::vector<double> px, py;
    std::vector<std::array<int, 2>> stack;
  };
  void refit(const Vertices& V, Scratch& s) const;
  bool loop_is_simple(int loop, const double* ax, const double* X, double extent, Scratch& s) const;
  bool patch_is_flat(int node, const double* X, Scratch& s) const;
  bool union_is_flat(const AdjPair& r, const double* X, Scratch& s) const;
  // The descent rule of pair(a, b): split the larger node (a on ties, unless a is a leaf).
  bool split_first(int a, int b) const {
    const Node& na = nodes[a];
    const Node& nb = nodes[b];
    return nb.left < 0 || (na.left >= 0 && na.end - na.begin >= nb.end - nb.begin);
  }
  template <class OnPair>
  void traverse(const double* X, Scratch& s, bool adjacent, DetectorStats& st,
                OnPair&& on_pair) const;
};

// ---------------------------------------------------------------------------------------
// Construction

void SelfCollisionDetector::Impl::build(const Vertices& ref) {
  const int nf = int(F.rows());
  nodes.clear();
  perm.clear();
  if (nf == 0) {
    nodes.push_back(Node{0, 0, -1, -1, -1});
    Fp.resize(0, 3);
    return;
  }
  // Reference-pose geometry of the triangles.
  std::vector<Vec3> nrm(nf), cen(nf);
  std::vector<double> area(nf), tperim(nf);
  for (int t = 0; t < nf; ++t) {
    const Vec3 a = ref.row(F(t, 0)).transpose(), b = ref.row(F(t, 1)).transpose(),
               c = ref.row(F(t, 2)).transpose();
    const Vec3 n = (b - a).cross(c - a);
    const double len = n.norm();
    area[t] = 0.5 * len;
    nrm[t] = len > 0 ? Vec3(n / len) : Vec3::Zero();
    cen[t] = (a + b + c) / 3.0;
    tperim[t] = (b - a).norm() + (c - b).norm() + (a - c).norm();
  }
  // Dual graph: triangles sharing an (undirected) edge.
  std::vector<std::array<int, 3>> he;
  he.reserve(3 * size_t(nf));
  for (int t = 0; t < nf; ++t)
    for (int k = 0; k < 3; ++k) {
      const int u = F(t, k), v = F(t, (k + 1) % 3);
      if (u != v) he.push_back({std::min(u, v), std::max(u, v), t});
    }
  std::sort(he.begin(), he.end());
  struct Dual {
    int t1, t2;
    double len;
  };
  std::vector<Dual> dual;
  for (size_t i = 0; i < he.size();) {
    size_t j = i;
    while (j < he.size() && he[j][0] == he[i][0] && he[j][1] == he[i][1]) ++j;
    const double len = (ref.row(he[i][0]) - ref.row(he[i][1])).norm();
    for (size_t x = i; x < j; ++x)
      for (size_t y = x + 1; y < j; ++y)
        if (he[x][2] != he[y][2]) dual.push_back({he[x][2], he[y][2], len});
    i = j;
  }
  const VertexFaceAdjacency vf = vertex_face_adjacency(F, nv);

  // Temporary binary tree; leaves hold one triangle each.
  struct TNode {
    int left = -1, right = -1, tri = -1;
  };
  std::vector<TNode> tn(nf);
  for (int t = 0; t < nf; ++t) tn[t].tri = t;
  struct Cluster {
    int node;
    std::vector<int> tris;
    Vec3 nsum;  // area-weighted normal sum
    Vec3 csum;  // sum of triangle centroids
    double area, perim;
  };
  std::vector<Cluster> cl(nf);
  std::vector<int> label(nf);
  for (int t = 0; t < nf; ++t) {
    cl[t] = Cluster{t, {t}, area[t] * nrm[t], cen[t], area[t], tperim[t]};
    label[t] = t;
  }
  auto key_of = [](int a, int b) { return (std::uint64_t(std::uint32_t(a)) << 32) | std::uint32_t(b); };
  struct Cand {
    std::uint64_t key;
    int e = 0, v = 0;
    double len = 0, cost = 0;
  };
  std::vector<std::pair<std::uint64_t, double>> eent;
  std::vector<std::uint64_t> vent;
  std::vector<Cand> cands;
  std::vector<int> order, labs;
  while (cl.size() > 1) {
    eent.clear();
    for (const Dual& d : dual) {
      const int A = label[d.t1], B = label[d.t2];
      if (A != B) eent.push_back({key_of(std::min(A, B), std::max(A, B)), d.len});
    }
    if (eent.empty()) break;
    std::sort(eent.begin(), eent.end());
    cands.clear();
    for (const auto& [k, len] : eent) {
      if (cands.empty() || cands.back().key != k) cands.push_back(Cand{k});
      ++cands.back().e;
      cands.back().len += len;
    }
    vent.clear();
    for (int v = 0; v < nv; ++v) {
      labs.clear();
      for (int i = vf.offsets[v]; i < vf.offsets[v + 1]; ++i) labs.push_back(label[vf.faces[i]]);
      std::sort(labs.begin(), labs.end());
      labs.erase(std::unique(labs.begin(), labs.end()), labs.end());
      for (size_t x = 0; x < labs.size(); ++x)
        for (size_t y = x + 1; y < labs.size(); ++y) vent.push_back(key_of(labs[x], labs[y]));
    }
    std::sort(vent.begin(), vent.end());
    {
      size_t c = 0;
      for (std::uint64_t k : vent) {
        while (c < cands.size() && cands[c].key < k) ++c;
        if (c < cands.size() && cands[c].key == k) ++cands[c].v;
      }
    }
    for (Cand& c : cands) {
      const Cluster& A = cl[c.key >> 32];
      const Cluster& B = cl[c.key & 0xffffffffu];
      const Vec3 S = A.nsum + B.nsum;
      const double slen = S.norm();
      double mindot = -1;
      if (slen > 0) {
        mindot = 1;
        const Vec3 ax = S / slen;
        for (const Cluster* X : {&A, &B})
          for (int t : X->tris)
            if (area[t] > 0) mindot = std::min(mindot, nrm[t].dot(ax));
      }
      const double ar = A.area + B.area;
      const double per = std::max(0.0, A.perim + B.perim - 2 * c.len);
      const double compact = ar > 0 ? per * per / (4 * M_PI * ar) : 100.0;
      const bool disk = c.v - c.e == 1;
      c.cost = compact + kFlatWeight * (1 - mindot) + (mindot < 0.25 ? kConePenalty : 0.0) +
               (disk ? 0.0 : kDiskPenalty);
    }
    order.resize(cands.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int x, int y) {
      if (cands[x].cost != cands[y].cost) return cands[x].cost < cands[y].cost;
      return cands[x].key < cands[y].key;
    });
    std::vector<char> matched(cl.size(), 0);
    std::vector<Cluster> next;
    next.reserve(cl.size());
    for (int i : order) {
      const int a = int(cands[i].key >> 32), b = int(cands[i].key & 0xffffffffu);
      if (matched[a] || matched[b]) continue;
      matched[a] = matched[b] = 1;
      Cluster& A = cl[a];
      Cluster& B = cl[b];
      TNode node;
      node.left = A.node;
      node.right = B.node;
      tn.push_back(node);
      Cluster m{int(tn.size()) - 1, std::move(A.tris), A.nsum + B.nsum, A.csum + B.csum,
                A.area + B.area, std::max(0.0, A.perim + B.perim - 2 * cands[i].len)};
      m.tris.insert(m.tris.end(), B.tris.begin(), B.tris.end());
      next.push_back(std::move(m));
    }
    for (size_t i = 0; i < cl.size(); ++i)
      if (!matched[i]) next.push_back(std::move(cl[i]));
    cl = std::move(next);
    for (size_t i = 0; i < cl.size(); ++i)
      for (int t : cl[i].tris) label[t] = int(i);
  }
  // Whatever is not edge-connected (components, soups): top-down median split of the
  // cluster centroids.
  int root;
  {
    std::vector<Vec3> cc(cl.size());
    std::vector<int> ids(cl.size());
    for (size_t i = 0; i < cl.size(); ++i) {
      cc[i] = cl[i].csum / double(cl[i].tris.size());
      ids[i] = int(i);
    }
    // (range begin, range end, tmp node to fill or -1 for the root)
    struct Job {
      int b, e, slot, side;
    };
    std::vector<Job> jobs{{0, int(ids.size()), -1, 0}};
    root = -1;
    while (!jobs.empty()) {
      const Job j = jobs.back();
      jobs.pop_back();
      int id;
      if (j.e - j.b == 1) {
        id = cl[ids[j.b]].node;
      } else {
        Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
        for (int i = j.b; i < j.e; ++i) {
          lo = lo.cwiseMin(cc[ids[i]]);
          hi = hi.cwiseMax(cc[ids[i]]);
        }
        int axis;
        (hi - lo).maxCoeff(&axis);
        const int mid = j.b + (j.e - j.b) / 2;
        std::nth_element(ids.begin() + j.b, ids.begin() + mid, ids.begin() + j.e, [&](int x, int y) {
          if (cc[x][axis] != cc[y][axis]) return cc[x][axis] < cc[y][axis];
          return x < y;
        });
        tn.push_back(TNode{});
        id = int(tn.size()) - 1;
        jobs.push_back({j.b, mid, id, 0});
        jobs.push_back({mid, j.e, id, 1});
      }
      if (j.slot < 0)
        root = id;
      else
        (j.side == 0 ? tn[j.slot].left : tn[j.slot].right) = id;
    }
  }
  // Preorder layout: children after parents, leaves left to right give the permutation.
  nodes.reserve(tn.size());
  nodes.push_back(Node{});
  std::vector<std::array<int, 2>> todo{{root, 0}};
  while (!todo.empty()) {
    const auto [t, n] = todo.back();
    todo.pop_back();
    if (tn[t].left < 0) {
      nodes[n].begin = int(perm.size());
      perm.push_back(tn[t].tri);
      nodes[n].end = int(perm.size());
      continue;
    }
    const int l = int(nodes.size());
    nodes.push_back(Node{});
    nodes.push_back(Node{});
    nodes[n].left = l;
    nodes[n].right = l + 1;
    todo.push_back({tn[t].right, l + 1});
    todo.push_back({tn[t].left, l});
  }
  for (int n = int(nodes.size()) - 1; n >= 0; --n)
    if (nodes[n].left >= 0) {
      nodes[n].begin = nodes[nodes[n].left].begin;
      nodes[n].end = nodes[nodes[n].right].end;
    }
  Fp.resize(nf, 3);
  for (int r = 0; r < nf; ++r) Fp.row(r) = F.row(perm[r]);
  if (options.normal_cone_culling) classify_patches(ref);
}

// Is the union of hierarchy-order triangle ranges [b1, e1) and [b2, e2) an oriented
// topological disk? If so its boundary loop (counter-clockwise seen from the normals' side)
// is left in tp.loop. Checks: no degenerate, duplicated or non-manifold half-edge, at most
// one boundary edge leaving each vertex, Euler characteristic 1, all boundary edges on one
// loop, edge-connected. (An edge-connected, oriented, edge-manifold patch with one boundary
// loop and chi = 1 is a disk, or a disk with closed pieces pinched on at vertices; a closed
// piece has normals summing to zero, so it never passes the normal-cone test.)
bool SelfCollisionDetector::Impl::disk_loop(int b1, int e1, int b2, int e2, Topo& tp) const {
  const int stamp = ++tp.stamp;
  auto in = [&](int p) { return (p >= b1 && p < e1) || (p >= b2 && p < e2); };
  long long nV = 0, nE = 0, nB = 0;
  int start = -1;
  const int range[2][2] = {{b1, e1}, {b2, e2}};
  for (const auto& r : range)
    for (int p = r[0]; p < r[1]; ++p)
      for (int k = 0; k < 3; ++k) {
        const int h = 3 * p + k;
        if (tp.irregular[h]) return false;
        const int u = Fp(p, k), v = Fp(p, (k + 1) % 3);
        if (tp.vstamp[u] != stamp) {
          tp.vstamp[u] = stamp;
          tp.vnext[u] = -1;
          ++nV;
        }
        const int tw = tp.twin[h];
        if (tw >= 0 && in(tw / 3)) {
          if (u < v) ++nE;
        } else {
          ++nE;
          ++nB;
          if (tp.vnext[u] != -1) return false;  // two boundary edges leave u: pinch
          tp.vnext[u] = v;
          start = u;
        }
      }
  const long long nT = (e1 - b1) + (e2 - b2);
  if (nB == 0 || nV - nE + nT != 1) return false;
  auto& loop = tp.loop;
  loop.clear();
  int cur = start;
  do {
    loop.push_back(cur);
    if ((long long)loop.size() > nB) return false;
    const int nx = tp.vnext[cur];
    if (nx < 0 || tp.vstamp[nx] != stamp) return false;
    cur = nx;
  } while (cur != start);
  if ((long long)loop.size() != nB) return false;
  // Edge-connected?
  auto& q = tp.tmp;
  q.clear();
  const int first = e1 > b1 ? b1 : b2;
  q.push_back(first);
  tp.tstamp[first] = stamp;
  long long cnt = 1;
  while (!q.empty()) {
    const int p = q.back();
    q.pop_back();
    for (int k = 0; k < 3; ++k) {
      const int tw = tp.twin[3 * p + k];
      if (tw < 0) continue;
      const int o = tw / 3;
      if (in(o) && tp.tstamp[o] != stamp) {
        tp.tstamp[o] = stamp;
        ++cnt;
        q.push_back(o);
      }
    }
  }
  return cnt == nT;
}

// Stores a loop with its star centre: the interior vertex of the patch (triangle ranges
// [b1, e1), [b2, e2)) about which the loop, projected along the reference normal sum, is most
// clearly star-shaped (largest minimum of cross / (|u|_1 |w|_1) over the edges), when that
// beats the loop's centroid. Only a heuristic for speed: the test is exact for any centre.
int SelfCollisionDetector::Impl::store_loop(const std::vector<int>& loop, int b1, int e1, int b2,
                                            int e2, Topo& tp) {
  loop_vertices.insert(loop_vertices.end(), loop.begin(), loop.end());
  loop_offsets.push_back(int(loop_vertices.size()));
  max_loop = std::max(max_loop, int(loop.size()));
  const int m = int(loop.size());
  int best_v = -1;
  if (tp.ref && m >= 3 && m <= 512) {
    const Vertices& R = *tp.ref;
    Vec3 S = Vec3::Zero();
    for (int p = b1; p < e1; ++p) S += tp.refn[p];
    for (int p = b2; p < e2; ++p) S += tp.refn[p];
    if (S.norm() > 0) {
      const Vec3 ax = S.normalized();
      const Vec3 h = std::fabs(ax[0]) < 0.6 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
      const Vec3 u = ax.cross(h).normalized(), v = ax.cross(u);
      std::vector<double> px(m), py(m);
      for (int i = 0; i < m; ++i) {
        const Vec3 q = R.row(loop[i]).transpose();
        px[i] = u.dot(q);
        py[i] = v.dot(q);
      }
      auto score = [&](double cx, double cy) {
        double worst = INFINITY;
        double ux = px[m - 1] - cx, uy = py[m - 1] - cy;
        double ru = std::fabs(ux) + std::fabs(uy);
        for (int j = 0; j < m && worst > -INFINITY; ++j) {
          const double wx = px[j] - cx, wy = py[j] - cy;
          const double rw = std::fabs(wx) + std::fabs(wy);
          const double cr = ux * wy - uy * wx;
          worst = std::min(worst, ru > 0 && rw > 0 ? cr / (ru * rw) : -INFINITY);
          ux = wx, uy = wy, ru = rw;
        }
        return worst;
      };
      double cx = 0, cy = 0;
      for (int i = 0; i < m; ++i) cx += px[i], cy += py[i];
      double best = score(cx / m, cy / m);
      const int stamp = ++tp.stamp;
      for (int x : loop) tp.vstamp[x] = stamp;
      int tried = 0;
      for (const auto& r : {std::array<int, 2>{b1, e1}, std::array<int, 2>{b2, e2}})
        for (int p = r[0]; p < r[1] && tried < 256; ++p)
          for (int k = 0; k < 3; ++k) {
            const int x = Fp(p, k);
            if (tp.vstamp[x] == stamp) continue;
            tp.vstamp[x] = stamp;
            ++tried;
            const Vec3 q = R.row(x).transpose();
            const double sc = score(u.dot(q), v.dot(q));
            if (sc > best) best = sc, best_v = x;
          }
    }
  }
  loop_center.push_back(best_v);
  return int(loop_offsets.size()) - 2;
}

// Record of the adjacent pair (a, b) with shared vertices `shared`, and recursively of the
// adjacent sub-pairs its descent reaches.
int SelfCollisionDetector::Impl::make_record(int a, int b, std::vector<int> shared, Topo& tp,
                                             bool top) {
  const int idx = int(adj.size());
  adj.emplace_back();
  adj[idx].a = a;
  adj[idx].b = b;
  const Node& na = nodes[a];
  const Node& nb = nodes[b];
  const int size = (na.end - na.begin) + (nb.end - nb.begin);
  // The record of a node's two children (top) gets no loop: their union is the node's patch,
  // with the same normal sum (bitwise) and loop, which the traversal has just failed to cull.
  if (size >= kMinUnion && !top) {
    // Only unions whose normals lie in an open half-space on the reference pose are given a
    // loop (a heuristic to save memory; exactness does not depend on it).
    Vec3 S = Vec3::Zero();
    for (int p = na.begin; p < na.end; ++p) S += tp.refn[p];
    for (int p = nb.begin; p < nb.end; ++p) S += tp.refn[p];
    bool flat = true;
    for (int p = na.begin; p < na.end && flat; ++p) flat = tp.refn[p].dot(S) > 0;
    for (int p = nb.begin; p < nb.end && flat; ++p) flat = tp.refn[p].dot(S) > 0;
    if (flat && disk_loop(na.begin, na.end, nb.begin, nb.end, tp)) adj[idx].loop = store_loop(tp.loop, na.begin, na.end, nb.begin, nb.end, tp);
  }
  if (na.left < 0 && nb.left < 0) {
    // Single triangles sharing a vertex (the record exists only when they share one).
    adj[idx].pure = na.end - na.begin == 1 && nb.end - nb.begin == 1;
    return idx;
  }
  int c[2][2];
  if (split_first(a, b)) {
    c[0][0] = na.left, c[0][1] = b, c[1][0] = na.right, c[1][1] = b;
  } else {
    c[0][0] = a, c[0][1] = nb.left, c[1][0] = a, c[1][1] = nb.right;
  }
  for (int i = 0; i < 2; ++i) {
    // The shared vertices of the sub-pair: those of `shared` that lie in both sub-nodes.
    std::vector<int> sub;
    const Node& x = nodes[c[i][0]];
    const Node& y = nodes[c[i][1]];
    for (int v : shared) {
      auto inside = [&](const Node& n) {
        auto lo = tp.vf.faces.begin() + tp.vf.offsets[v], hi = tp.vf.faces.begin() + tp.vf.offsets[v + 1];
        auto it = std::lower_bound(lo, hi, n.begin);
        return it != hi && *it < n.end;
      };
      if (inside(x) && inside(y)) sub.push_back(v);
    }
    if (!sub.empty()) {
      const int r = make_record(c[i][0], c[i][1], std::move(sub), tp);
      adj[idx].child[i] = r;
    }
  }
  for (int i = 0; i < 2; ++i)
    if (adj[idx].child[i] >= 0 && adj[adj[idx].child[i]].pure) adj[idx].child_pure |= 1 << i;
  adj[idx].pure = adj[idx].child[0] >= 0 && adj[idx].child[1] >= 0 && adj[adj[idx].child[0]].pure &&
                  adj[adj[idx].child[1]].pure;
  return idx;
}

// Marks the internal nodes whose patch is an oriented topological disk and stores its
// boundary loop; enumerates the adjacent pairs of the sibling descents with their union loops.
void SelfCollisionDetector::Impl::classify_patches(const Vertices& ref) {
  const int nf = int(Fp.rows());
  Topo tp;
  tp.twin.assign(3 * size_t(nf), -1);
  tp.irregular.assign(3 * size_t(nf), 0);
  tp.vstamp.assign(nv, 0);
  tp.vnext.assign(nv, -1);
  tp.tstamp.assign(nf, 0);
  tp.vf = vertex_face_adjacency(Fp, nv);
  tp.ref = &ref;
  tp.refn.resize(nf);
  for (int p = 0; p < nf; ++p) {
    const Vec3 a = ref.row(Fp(p, 0)).transpose(), b = ref.row(Fp(p, 1)).transpose(),
               c = ref.row(Fp(p, 2)).transpose();
    tp.refn[p] = (b - a).cross(c - a);
  }
  {
    std::vector<std::array<int, 3>> he;  // (u, v, half-edge)
    he.reserve(3 * size_t(nf));
    for (int p = 0; p < nf; ++p)
      for (int k = 0; k < 3; ++k) he.push_back({Fp(p, k), Fp(p, (k + 1) % 3), 3 * p + k});
    std::sort(he.begin(), he.end());
    auto range_of = [&](int u, int v) {
      auto lo = std::lower_bound(he.begin(), he.end(), std::array<int, 3>{u, v, -1});
      auto hi = lo;
      while (hi != he.end() && (*hi)[0] == u && (*hi)[1] == v) ++hi;
      return std::make_pair(lo, hi);
    };
    for (size_t i = 0; i < he.size();) {
      const int u = he[i][0], v = he[i][1];
      size_t j = i;
      while (j < he.size() && he[j][0] == u && he[j][1] == v) ++j;
      const auto [tlo, thi] = range_of(v, u);
      const bool bad = u == v || j - i > 1 || thi - tlo > 1;
      for (size_t x = i; x < j; ++x) {
        tp.irregular[he[x][2]] = bad;
        if (!bad && thi - tlo == 1) tp.twin[he[x][2]] = (*tlo)[2];
      }
      i = j;
    }
  }
  node_adj.assign(nodes.size(), -1);
  for (size_t n = 0; n < nodes.size(); ++n) {
    Node& node = nodes[n];
    if (node.left < 0) continue;  // leaves are tested directly
    if (node.end - node.begin >= kMinPatch && disk_loop(node.begin, node.end, 0, 0, tp))
      node.patch = store_loop(tp.loop, node.begin, node.end, 0, 0, tp);
    // Vertices shared by the two children.
    const Node& l = nodes[node.left];
    const Node& r = nodes[node.right];
    const int stamp = ++tp.stamp;
    std::vector<int> shared;
    for (int p = l.begin; p < l.end; ++p)
      for (int k = 0; k < 3; ++k) {
        const int v = Fp(p, k);
        if (tp.vstamp[v] == stamp) continue;
        tp.vstamp[v] = stamp;
        auto lo = tp.vf.faces.begin() + tp.vf.offsets[v], hi = tp.vf.faces.begin() + tp.vf.offsets[v + 1];
        auto it = std::lower_bound(lo, hi, r.begin);
        if (it != hi && *it < r.end) shared.push_back(v);
      }
    if (!shared.empty()) node_adj[n] = make_record(node.left, node.right, std::move(shared), tp, true);
  }
  node_pure.assign(nodes.size(), 0);
  for (size_t n = 0; n < nodes.size(); ++n)
    if (node_adj[n] >= 0) node_pure[n] = adj[node_adj[n]].pure;
}

// ---------------------------------------------------------------------------------------
// Per pose

void SelfCollisionDetector::Impl::refit(const Vertices& V, Scratch& s) const {
  const int nn = int(nodes.size());
  const bool cones = options.normal_cone_culling;  // the normals only serve the culling
  s.box.resize(nn);
  if (cones) {
    s.nsum.resize(nn);
    s.tri.resize(Fp.rows());
  }
  if (int(s.px.size()) < max_loop + 2) {  // padded: see polygon_is_simple
    s.px.resize(max_loop + 2);
    s.py.resize(max_loop + 2);
  }
  const double* X = V.data();
  Nsum* ns = s.nsum.data();
  TriN* tri = s.tri.data();
  Box* box = s.box.data();
  const int* fp = Fp.data();  // row-major #F x 3
  for (int n = nn - 1; n >= 0; --n) {
    const Node& node = nodes[n];
    Box& bx = box[n];
    if (node.left < 0) {
      // Local accumulators (the compiler cannot tell that box, tri and X do not alias).
      double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
      double S[3] = {0, 0, 0};
      for (int t = node.begin; t < node.end; ++t) {
        const double* a = X + 3 * fp[3 * t];
        const double* b = X + 3 * fp[3 * t + 1];
        const double* c = X + 3 * fp[3 * t + 2];
        for (int d = 0; d < 3; ++d) {
          lo[d] = std::min(lo[d], std::min(a[d], std::min(b[d], c[d])));
          hi[d] = std::max(hi[d], std::max(a[d], std::max(b[d], c[d])));
        }
        if (!cones) continue;
        const double e0[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        const double e1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const double nx = e0[1] * e1[2] - e0[2] * e1[1];
        const double ny = e0[2] * e1[0] - e0[0] * e1[2];
        const double nz = e0[0] * e1[1] - e0[1] * e1[0];
        // (|e0|^2 + |e1|^2) / 2 >= |e0||e1|.
        const double slack = kNormalSlack * 0.5 *
                             ((e0[0] * e0[0] + e0[1] * e0[1] + e0[2] * e0[2]) +
                              (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]));
        tri[t] = TriN{{nx, ny, nz}, slack};
        S[0] += nx, S[1] += ny, S[2] += nz;
      }
      for (int d = 0; d < 3; ++d) bx.lo[d] = lo[d], bx.hi[d] = hi[d];
      if (cones)
        for (int d = 0; d < 3; ++d) ns[n].s[d] = S[d];
    } else {
      const Box& l = box[node.left];
      const Box& r = box[node.right];
      for (int d = 0; d < 3; ++d) bx.lo[d] = std::min(l.lo[d], r.lo[d]), bx.hi[d] = std::max(l.hi[d], r.hi[d]);
      if (cones)
        for (int d = 0; d < 3; ++d) ns[n].s[d] = ns[node.left].s[d] + ns[node.right].s[d];
    }
  }
}

// Is the closed polygon (px, py) certainly simple? Every two non-adjacent edges must be
// certified disjoint (boxes apart, or one edge strictly on one side of the other's line) and
// every two consecutive edges must not fold back onto each other. Orientation signs are only
// trusted above a relative margin far above the rounding error of the projected coordinates
// (whose absolute error is a few ulps of `extent`), so a certified polygon is simple for the
// exact projection too.
//
// Candidate pairs (boxes, widened by the margin, overlapping) are found without sorting: the
// bounding box of the polygon is cut into kGrid slabs per axis, and for each slab b the
// bitmasks of the edges whose (widened) x-range starts at or before b, and ends at or after
// b, are prefix/suffix ORs; the edges whose x-range meets edge i's are then
// start[hi(i)] & end[lo(i)], and likewise in y. Slab indices are monotone in the
// coordinate, so every pair of overlapping boxes is a candidate; candidates then go through
// the exact box test and the orientation tests, so the decision is the same as testing all
// pairs. Polygons of more than 256 edges use an x-sorted sweep.
namespace {
constexpr int kGrid = 32;
constexpr int kMaxWords = 4;

inline int orient_sign2(const double* px, const double* py, double tol, int a, int b, int c) {
  const double bx = px[b] - px[a], by = py[b] - py[a], cx = px[c] - px[a], cy = py[c] - py[a];
  const double o = bx * cy - by * cx;
  const double lb = std::fabs(bx) + std::fabs(by), lc = std::fabs(cx) + std::fabs(cy);
  const double thr = tol * (lb + lc) + 1e-12 * lb * lc;
  return o > thr ? 1 : (o < -thr ? -1 : 0);
}

// Non-adjacent edges (i, i1) and (j, j1) certified disjoint (their boxes overlap).
inline bool edges_apart(const double* px, const double* py, double tol, int i, int i1, int j,
                        int j1) {
  const int s1 = orient_sign2(px, py, tol, i, i1, j), s2 = orient_sign2(px, py, tol, i, i1, j1);
  if (s1 != 0 && s1 == s2) return true;
  const int s3 = orient_sign2(px, py, tol, j, j1, i), s4 = orient_sign2(px, py, tol, j, j1, i1);
  return s3 != 0 && s3 == s4;
}

// All pairs of non-adjacent edges of the polygon (m <= 64 W) certified disjoint, with
// candidates from the slab bitmasks (W words per mask).
template <int W>
bool grid_pairs_apart(const double* px, const double* py, int m, double tol) {
  double bx0[64 * W], bx1[64 * W], by0[64 * W], by1[64 * W];
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (int i = 0; i < m; ++i) {
    const int i1 = i + 1 == m ? 0 : i + 1;
    bx0[i] = std::min(px[i], px[i1]) - tol;
    bx1[i] = std::max(px[i], px[i1]) + tol;
    by0[i] = std::min(py[i], py[i1]) - tol;
    by1[i] = std::max(py[i], py[i1]) + tol;
    xmin = std::min(xmin, bx0[i]);
    xmax = std::max(xmax, bx1[i]);
    ymin = std::min(ymin, by0[i]);
    ymax = std::max(ymax, by1[i]);
  }
  const double sx = xmax > xmin ? (kGrid - 0.5) / (xmax - xmin) : 0.0;
  const double sy = ymax > ymin ? (kGrid - 0.5) / (ymax - ymin) : 0.0;
  auto slab = [](double t, double lo, double sc) {
    const int k = int((t - lo) * sc);
    return k < 0 ? 0 : (k >= kGrid ? kGrid - 1 : k);
  };
  std::uint64_t xs[kGrid][W] = {}, xe[kGrid][W] = {}, ys[kGrid][W] = {}, ye[kGrid][W] = {};
  unsigned char ix0[64 * W], ix1[64 * W], iy0[64 * W], iy1[64 * W];
  for (int i = 0; i < m; ++i) {
    const std::uint64_t bit = std::uint64_t(1) << (i & 63);
    const int w = i >> 6;
    ix0[i] = (unsigned char)slab(bx0[i], xmin, sx);
    ix1[i] = (unsigned char)slab(bx1[i], xmin, sx);
    iy0[i] = (unsigned char)slab(by0[i], ymin, sy);
    iy1[i] = (unsigned char)slab(by1[i], ymin, sy);
    xs[ix0[i]][w] |= bit;
    xe[ix1[i]][w] |= bit;
    ys[iy0[i]][w] |= bit;
    ye[iy1[i]][w] |= bit;
  }
  for (int b = 1; b < kGrid; ++b)
    for (int w = 0; w < W; ++w) xs[b][w] |= xs[b - 1][w], ys[b][w] |= ys[b - 1][w];
  for (int b = kGrid - 2; b >= 0; --b)
    for (int w = 0; w < W; ++w) xe[b][w] |= xe[b + 1][w], ye[b][w] |= ye[b + 1][w];
  for (int i = 0; i < m; ++i) {
    const int i1 = i + 1 == m ? 0 : i + 1;
    // Edges j >= i + 2, except j = m - 1 when i = 0 (adjacent through vertex 0).
    const int jmin = i + 2, jmax = i == 0 ? m - 2 : m - 1;
    for (int w = jmin >> 6; w < W && 64 * w <= jmax; ++w) {
      std::uint64_t cand = xs[ix1[i]][w] & xe[ix0[i]][w] & ys[iy1[i]][w] & ye[iy0[i]][w];
      if (64 * w < jmin) cand &= ~std::uint64_t(0) << (jmin - 64 * w);
      if (jmax - 64 * w < 63) cand &= ~(~std::uint64_t(0) << (jmax - 64 * w + 1));
      while (cand) {
        const int j = 64 * w + __builtin_ctzll(cand);
        cand &= cand - 1;
        if (bx0[j] > bx1[i] || bx0[i] > bx1[j] || by0[j] > by1[i] || by0[i] > by1[j]) continue;
        const int j1 = j + 1 == m ? 0 : j + 1;
        if (!edges_apart(px, py, tol, i, i1, j, j1)) return false;
      }
    }
  }
  return true;
}
}  // namespace

// px, py are padded: px[-1] = px[m - 1] and px[m] = px[0] (likewise py).
static bool polygon_is_simple(const double* px, const double* py, int m, double extent) {
  if (m < 3) return false;
  const double tol = 1e-10 * extent;
  // Consecutive edges (i-1, i), (i, i+1): not collinear, or pointing apart. First a
  // branch-free pass for the common case that every turn's orientation is certain.
  int uncertain = 0;
  for (int i = 0; i < m; ++i) {
    const double bx = px[i] - px[i - 1], by = py[i] - py[i - 1];
    const double cx = px[i + 1] - px[i - 1], cy = py[i + 1] - py[i - 1];
    const double o = bx * cy - by * cx;
    const double lb = std::fabs(bx) + std::fabs(by), lc = std::fabs(cx) + std::fabs(cy);
    const double thr = tol * (lb + lc) + 1e-12 * lb * lc;
    uncertain += !(std::fabs(o) > thr);
  }
  for (int i = 0; i < m && uncertain; ++i) {
    const int a = i == 0 ? m - 1 : i - 1, c = i + 1 == m ? 0 : i + 1;
    if (orient_sign2(px, py, tol, a, i, c) != 0) continue;
    const double ax = px[a] - px[i], ay = py[a] - py[i], cx = px[c] - px[i], cy = py[c] - py[i];
    const double la = std::fabs(ax) + std::fabs(ay), lc = std::fabs(cx) + std::fabs(cy);
    if (!(ax * cx + ay * cy < -(tol * (la + lc) + 1e-12 * la * lc))) return false;
  }
  if (m <= 64 * kMaxWords) {
    const int W = (m + 63) >> 6;
    switch (W) {
      case 1: return grid_pairs_apart<1>(px, py, m, tol);
      case 2: return grid_pairs_apart<2>(px, py, m, tol);
      case 3: return grid_pairs_apart<3>(px, py, m, tol);
      default: return grid_pairs_apart<4>(px, py, m, tol);
    }
  }
  // Sweep over the edges sorted by their left end; only edges whose x-ranges overlap meet.
  thread_local std::vector<double> ex;
  thread_local std::vector<int> order;
  ex.resize(4 * size_t(m));
  order.resize(m);
  for (int i = 0; i < m; ++i) {
    const int i1 = i + 1 == m ? 0 : i + 1;
    ex[4 * i + 0] = std::min(px[i], px[i1]) - tol;
    ex[4 * i + 1] = std::max(px[i], px[i1]) + tol;
    ex[4 * i + 2] = std::min(py[i], py[i1]) - tol;
    ex[4 * i + 3] = std::max(py[i], py[i1]) + tol;
    order[i] = i;
  }
  std::sort(order.begin(), order.end(), [&](int a, int b) { return ex[4 * a] < ex[4 * b]; });
  for (int k = 0; k < m; ++k) {
    const int i = order[k];
    const int i1 = i + 1 == m ? 0 : i + 1;
    const double xhi = ex[4 * i + 1], ylo = ex[4 * i + 2], yhi = ex[4 * i + 3];
    for (int k2 = k + 1; k2 < m; ++k2) {
      const int j = order[k2];
      if (ex[4 * j] > xhi) break;
      if (ex[4 * j + 3] < ylo || ex[4 * j + 2] > yhi) continue;
      const int j1 = j + 1 == m ? 0 : j + 1;
      if (j == i1 || i == j1) continue;  // consecutive: checked above
      if (!edges_apart(px, py, tol, i, i1, j, j1)) return false;
    }
  }
  return true;
}

// (2): the loop projected along the unit axis `ax` is strictly star-shaped around its
// centre (stored vertex or centroid) and winds once, or else polygon_is_simple. Every edge must turn strictly counter-clockwise around the centre
// (cross product above a relative margin far above the rounding error); then the winding
// number is the number of edges that cross the horizontal line through the centre upwards
// (such an edge crosses it on the positive side, at x = cross / (wy - uy) > 0).
// extent bounds the coordinate differences of the patch's vertices (its box size): the scale
// of the rounding errors of the projected coordinates.
bool SelfCollisionDetector::Impl::loop_is_simple(int loop, const double* ax, const double* X,
                                               double extent, Scratch& s) const {
  const double h[3] = {std::fabs(ax[0]) < 0.6 ? 1.0 : 0.0, std::fabs(ax[0]) < 0.6 ? 0.0 : 1.0, 0.0};
  double u[3] = {ax[1] * h[2] - ax[2] * h[1], ax[2] * h[0] - ax[0] * h[2], ax[0] * h[1] - ax[1] * h[0]};
  const double ul = 1.0 / std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
  u[0] *= ul, u[1] *= ul, u[2] *= ul;
  const double v[3] = {ax[1] * u[2] - ax[2] * u[1], ax[2] * u[0] - ax[0] * u[2], ax[0] * u[1] - ax[1] * u[0]};
  const int lb = loop_offsets[loop], le = loop_offsets[loop + 1];
  const int m = le - lb;
  const int* lv = loop_vertices.data() + lb;
  double* px = s.px.data() + 1;  // padded: px[-1] = px[m - 1], px[m] = px[0]
  double* py = s.py.data() + 1;
  const double* o = X + 3 * lv[0];
  double cx = 0, cy = 0;
  for (int i = 0; i < m; ++i) {
    const double* p = X + 3 * lv[i];
    const double d[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]};
    px[i] = u[0] * d[0] + u[1] * d[1] + u[2] * d[2];
    py[i] = v[0] * d[0] + v[1] * d[1] + v[2] * d[2];
    cx += px[i];
    cy += py[i];
  }
  px[-1] = px[m - 1], py[-1] = py[m - 1];
  px[m] = px[0], py[m] = py[0];
  if (loop_center[loop] >= 0) {
    // The stored centre vertex (a vertex of the patch: inside its box).
    const double* p = X + 3 * loop_center[loop];
    const double d[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]};
    cx = u[0] * d[0] + u[1] * d[1] + u[2] * d[2];
    cy = v[0] * d[0] + v[1] * d[1] + v[2] * d[2];
  } else {
    cx /= m;
    cy /= m;
  }
  {
    int crossings = 0;
    double ux = px[m - 1] - cx, uy = py[m - 1] - cy;
    // L1 norms bound the Euclidean ones from above: a larger margin, no square roots.
    double ru = std::fabs(ux) + std::fabs(uy);
    bool star = true;
    for (int j = 0; j < m; ++j) {
      const double wx = px[j] - cx, wy = py[j] - cy;
      const double cr = ux * wy - uy * wx;
      const double rw = std::fabs(wx) + std::fabs(wy);
      if (!(cr > 1e-10 * extent * (ru + rw) + 1e-12 * ru * rw)) {
        star = false;
        break;
      }
      crossings += (uy < 0) & (wy >= 0);
      ux = wx, uy = wy, ru = rw;
    }
    if (star) return crossings == 1;
  }
  return polygon_is_simple(px, py, m, extent);
}

namespace {
// (1) for the axis S on triangles [b, e) (see Nsum); s1 = |S|_1.
inline bool normals_positive(const TriN* tri, int b, int e, const double* S, double s1) {
  for (int t = b; t < e; ++t) {
    const TriN& x = tri[t];
    const double d = x.n[0] * S[0] + x.n[1] * S[1] + x.n[2] * S[2];
    const double n1 = std::fabs(x.n[0]) + std::fabs(x.n[1]) + std::fabs(x.n[2]);
    if (!(d > s1 * (kConeMargin * n1 + x.slack))) return false;
  }
  return true;
}
}  // namespace

// (1) directly on the node's triangles for the axis of their normal sum, (2) via its loop.
bool SelfCollisionDetector::Impl::patch_is_flat(int n, const double* X, Scratch& s) const {
  const Node& node = nodes[n];
  if (node.patch < 0) return false;
  const double* S = s.nsum[n].s;
  const double s1 = std::fabs(S[0]) + std::fabs(S[1]) + std::fabs(S[2]);
  if (!(s1 > 0) || !normals_positive(s.tri.data(), node.begin, node.end, S, s1)) return false;
  const double len = std::sqrt(S[0] * S[0] + S[1] * S[1] + S[2] * S[2]);
  const double ax[3] = {S[0] / len, S[1] / len, S[2] / len};
  const Box& b = s.box[n];
  const double extent = std::max(b.hi[0] - b.lo[0], std::max(b.hi[1] - b.lo[1], b.hi[2] - b.lo[2]));
  return loop_is_simple(node.patch, ax, X, extent, s);
}

bool SelfCollisionDetector::Impl::union_is_flat(const AdjPair& r, const double* X, Scratch& s) const {
  const double* A = s.nsum[r.a].s;
  const double* B = s.nsum[r.b].s;
  const double S[3] = {A[0] + B[0], A[1] + B[1], A[2] + B[2]};
  const double s1 = std::fabs(S[0]) + std::fabs(S[1]) + std::fabs(S[2]);
  if (!(s1 > 0)) return false;
  const Node& na = nodes[r.a];
  const Node& nb = nodes[r.b];
  if (!normals_positive(s.tri.data(), na.begin, na.end, S, s1) ||
      !normals_positive(s.tri.data(), nb.begin, nb.end, S, s1))
    return false;
  const double len = std::sqrt(S[0] * S[0] + S[1] * S[1] + S[2] * S[2]);
  const double ax[3] = {S[0] / len, S[1] / len, S[2] / len};
  const Box& ba = s.box[r.a];
  const Box& bb = s.box[r.b];
  double extent = 0;
  for (int d = 0; d < 3; ++d)
    extent = std::max(extent, std::max(ba.hi[d], bb.hi[d]) - std::min(ba.lo[d], bb.lo[d]));
  return loop_is_simple(r.loop, ax, X, extent, s);
}

// Visits every pair of triangles (hierarchy order indices) whose boxes overlap and that are
// not inside a culled patch or culled adjacent pair; calls on_pair(s, t, shared) where
// `shared` is the number of common vertices. on_pair returns true to stop the traversal.
template <class OnPair>
void SelfCollisionDetector::Impl::traverse(const double* X, Scratch& s, bool adjacent,
                                           DetectorStats& st, OnPair&& on_pair) const {
  if (nodes.empty()) return;
  auto& stack = s.stack;
  stack.clear();
  const bool cull = options.normal_cone_culling;
  // (n, -1) = self test of node n; (a, b) = pair test; (r, -2) = adjacent pair record r;
  // (a, -3 - b) = pair test whose boxes are known to overlap.
  stack.push_back({0, -1});
  const Box* box = s.box.data();
  auto leaf_pairs = [&](const Node& na, const Node& nb) {
    for (int s1 = na.begin; s1 < na.end; ++s1)
      for (int s2 = nb.begin; s2 < nb.end; ++s2) {
        const int sh = shared_vertex_count(Fp, s1, s2);
        if (sh && !adjacent) continue;
        ++st.triangle_tests;
        if (on_pair(s1, s2, sh)) return true;
      }
    return false;
  };
  // Pair (x, y) whose boxes overlap: descends without the stack while a sub-pair overlaps;
  // both sub-pairs' boxes are tested here (each counts as a box test), a second overlapping
  // one waits on the stack as a pre-tested pair (x, -3 - y). Returns true to stop.
  auto descend = [&](int x, int y) {
    for (;;) {
      const Node& nx = nodes[x];
      const Node& ny = nodes[y];
      if (nx.left < 0 && ny.left < 0) return leaf_pairs(nx, ny);
      int p0[2], p1[2];
      if (split_first(x, y)) {
        p0[0] = nx.left, p0[1] = y, p1[0] = nx.right, p1[1] = y;
      } else {
        p0[0] = x, p0[1] = ny.left, p1[0] = x, p1[1] = ny.right;
      }
      st.node_pairs += 2;
      const bool o0 = boxes_overlap(box[p0[0]], box[p0[1]]);
      const bool o1 = boxes_overlap(box[p1[0]], box[p1[1]]);
      if (o0 && o1) stack.push_back({p1[0], -3 - p1[1]});
      if (o0) {
        x = p0[0], y = p0[1];
      } else if (o1) {
        x = p1[0], y = p1[1];
      } else {
        return false;
      }
    }
  };
  while (!stack.empty()) {
    const auto [a, b] = stack.back();
    stack.pop_back();
    if (b == -1) {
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
      if (cull && patch_is_flat(a, X, s)) {
        ++st.culled_patches;
        continue;
      }
      // (A leaf of at most one triangle has no self pairs: not pushed.)
      for (const int c : {na.left, na.right})
        if (nodes[c].left >= 0 || nodes[c].end - nodes[c].begin > 1) stack.push_back({c, -1});
      if (cull && node_adj[a] >= 0) {
        const int ra = node_adj[a];
        if (adjacent || !node_pure[a]) {
          __builtin_prefetch(&adj[ra]);
          stack.push_back({ra, -2});
        }
      }
      else
        stack.push_back({na.left, na.right});
      continue;
    }
    if (b <= -3) {  // a pair whose boxes were already found overlapping
      if (descend(a, -3 - b)) return;
      continue;
    }
    if (b == -2) {
      ++st.node_pairs;
      const AdjPair& r = adj[a];
      if (cull && r.loop >= 0 && union_is_flat(r, X, s)) {
        ++st.culled_patches;
        continue;
      }
      const Node& na = nodes[r.a];
      const Node& nb = nodes[r.b];
      if (na.left < 0 && nb.left < 0) {
        if (leaf_pairs(na, nb)) return;
        continue;
      }
      const bool first = split_first(r.a, r.b);
      for (int i = 0; i < 2; ++i) {
        if (r.child[i] >= 0) {
          if (adjacent || !(r.child_pure >> i & 1)) {
            __builtin_prefetch(&adj[r.child[i]]);
            stack.push_back({r.child[i], -2});
          }
        }
        else if (first)
          stack.push_back({i ? na.right : na.left, r.b});
        else
          stack.push_back({r.a, i ? nb.right : nb.left});
      }
      continue;
    }
    ++st.node_pairs;
    if (!boxes_overlap(box[a], box[b])) continue;
    if (descend(a, b)) return;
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
  const double* X = V.data();
  CollisionResult result;
  DetectorStats st;
  const auto& perm = impl_->perm;
  const Faces& Fp = impl_->Fp;
  impl_->traverse(X, scratch, request.adjacent, st, [&](int s, int t, int shared) {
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
  const double* X = V.data();
  bool hit = false;
  DetectorStats st;
  const Faces& Fp = impl_->Fp;
  impl_->traverse(X, scratch, false, st, [&](int s, int t, int shared) {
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
