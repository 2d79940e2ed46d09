// FCL 0.7 baselines for exact self-collision. See fcl_baseline.h.
//
// Notes on FCL 0.7 behaviour that these functions rely on (checked against the 0.7.0 headers):
//  * fcl::collide(&obj, &obj, ...) on a BVHModel<OBBRSS> runs collisionRecurse(root, root) of
//    the model against itself, so every leaf pair is tested in both orders (i, j) and (j, i),
//    and every triangle against itself (i, i), which always "intersects". All of these land
//    in the result's contact list; we normalise, drop the diagonal and shared-vertex pairs, and
//    deduplicate.
//  * The traversal stops as soon as request.isSatisfied(result), i.e. when
//    num_max_contacts <= numContacts() (and no cost is requested). With num_max_contacts =
//    SIZE_MAX this never happens, so no pair is lost.
//  * fcl::detail::selfCollide(node) runs selfCollisionRecurse(node, 0): for every inner node
//    it recurses into both children and then collides the two children's subtrees with
//    collisionRecurse, so every unordered pair of distinct leaves is visited exactly once
//    (BVTesting permitting) and a leaf is never tested against itself. Between the calls it
//    asks node->canStop(); our node returns false there.
//  * BVHModel leaves hold exactly one triangle, and BVNode::primitiveId() is the index of
//    the triangle in the order it was added (FCL permutes primitive_indices, not
//    tri_indices), so ids from contacts / leaves are rows of F.
#include "collision/fcl_baseline.h"

#include <fcl/fcl.h>
#include <fcl/narrowphase/detail/traversal/collision/mesh_collision_traversal_node.h>
#include <fcl/narrowphase/detail/traversal/collision_node.h>

#include <algorithm>
#include <cstddef>
#include <limits>
#include <memory>
#include <string>

#include "mesh/errors.h"

namespace lcol {
namespace {

// Index and coordinate checks so that FCL never reads out of bounds.
void check_input(const Vertices& V, const Faces& F, const char* fn) {
  const Eigen::Index nv = V.rows();
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= nv)
        throw InvalidArgument(std::string(fn) + ": face " + std::to_string(f) +
                              " has vertex index " + std::to_string(F(f, k)) +
                              " out of range [0, " + std::to_string(nv) + ")");
  if (!V.allFinite())
    throw InvalidArgument(std::string(fn) + ": vertex coordinates must be finite");
}

inline bool share_vertex(const Faces& F, int a, int b) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (F(a, i) == F(b, j)) return true;
  return false;
}

template <typename BV>
std::shared_ptr<fcl::BVHModel<BV>> build_model(const Vertices& V, const Faces& F) {
  std::vector<fcl::Vector3d> points(static_cast<std::size_t>(V.rows()));
  for (Eigen::Index i = 0; i < V.rows(); ++i) points[i] = fcl::Vector3d(V(i, 0), V(i, 1), V(i, 2));
  std::vector<fcl::Triangle> tris(static_cast<std::size_t>(F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    tris[f] = fcl::Triangle(static_cast<std::size_t>(F(f, 0)), static_cast<std::size_t>(F(f, 1)),
                            static_cast<std::size_t>(F(f, 2)));
  auto model = std::make_shared<fcl::BVHModel<BV>>();
  int rc = model->beginModel(static_cast<int>(tris.size()), static_cast<int>(points.size()));
  if (rc == fcl::BVH_OK) rc = model->addSubModel(points, tris);
  if (rc == fcl::BVH_OK) rc = model->endModel();
  if (rc != fcl::BVH_OK) throw Error("FCL BVHModel construction failed (code " + std::to_string(rc) + ")");
  return model;
}

void sort_unique(std::vector<std::array<int, 2>>& pairs) {
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
}

// Self-collision traversal node over one BVHModel<AABB>: skips pairs sharing a vertex, runs
// FCL's own triangle test, and records every intersecting pair; never stops early.
class SelfCollisionNode : public fcl::detail::MeshCollisionTraversalNode<fcl::AABBd> {
 public:
  explicit SelfCollisionNode(const Faces& F) : F_(F) {}

  void leafTesting(int b1, int b2) const override {
    if (this->enable_statistics) this->num_leaf_tests++;
    const int t1 = this->model1->getBV(b1).primitiveId();
    const int t2 = this->model2->getBV(b2).primitiveId();
    if (t1 == t2 || share_vertex(F_, t1, t2)) return;
    const fcl::Triangle& a = this->tri_indices1[t1];
    const fcl::Triangle& b = this->tri_indices2[t2];
    const fcl::Vector3d* v1 = this->vertices1;
    const fcl::Vector3d* v2 = this->vertices2;
    if (fcl::detail::Intersect<double>::intersect_Triangle(v1[a[0]], v1[a[1]], v1[a[2]],
                                                           v2[b[0]], v2[b[1]], v2[b[2]]))
      pairs.push_back({std::min(t1, t2), std::max(t1, t2)});
  }

  bool canStop() const override { return false; }

  mutable std::vector<std::array<int, 2>> pairs;

 private:
  const Faces& F_;
};

}  // namespace

std::vector<std::array<int, 2>> fcl_paper_self_collisions(const Vertices& V, const Faces& F) {
  check_input(V, F, "fcl_paper_self_collisions");
  if (F.rows() < 2) return {};

  auto model = build_model<fcl::OBBRSSd>(V, F);
  fcl::CollisionObjectd obj(model, fcl::Transform3d::Identity());

  // All contacts, no contact geometry: the traversal never satisfies the request, so it
  // never stops early.
  fcl::CollisionRequestd request(std::numeric_limits<std::size_t>::max(), false);
  fcl::CollisionResultd result;
  fcl::collide(&obj, &obj, request, result);

  std::vector<std::array<int, 2>> pairs;
  const std::size_t n = result.numContacts();
  pairs.reserve(n / 2 + 1);
  for (std::size_t i = 0; i < n; ++i) {
    const fcl::Contactd& c = result.getContact(i);
    const int a = static_cast<int>(c.b1), b = static_cast<int>(c.b2);
    if (a == b || share_vertex(F, a, b)) continue;
    pairs.push_back({std::min(a, b), std::max(a, b)});
  }
  sort_unique(pairs);
  return pairs;
}

std::vector<std::array<int, 2>> fcl_self_traversal_collisions(const Vertices& V,
                                                              const Faces& F) {
  check_input(V, F, "fcl_self_traversal_collisions");
  if (F.rows() < 2) return {};

  auto model = build_model<fcl::AABBd>(V, F);

  // What fcl::detail::initialize(MeshCollisionTraversalNode&, ...) does for identity
  // transforms, with model1 == model2.
  fcl::CollisionRequestd request(std::numeric_limits<std::size_t>::max(), false);
  fcl::CollisionResultd result;
  SelfCollisionNode node(F);
  node.model1 = model.get();
  node.model2 = model.get();
  node.tf1.setIdentity();
  node.tf2.setIdentity();
  node.vertices1 = model->vertices;
  node.vertices2 = model->vertices;
  node.tri_indices1 = model->tri_indices;
  node.tri_indices2 = model->tri_indices;
  node.request = request;
  node.result = &result;
  node.cost_density = model->cost_density * model->cost_density;

  fcl::detail::selfCollide(&node);

  sort_unique(node.pairs);  // each unordered pair is visited once; sort for the contract
  return std::move(node.pairs);
}

}  // namespace lcol
