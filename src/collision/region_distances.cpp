#include "collision/region_distances.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "collision/clearance.h"
#include "mesh/errors.h"

namespace lcol {

RegionDistances::RegionDistances(const Vertices& reference, const ContactRegions& regions,
                                 RegionDistanceOptions options)
    : options_(options), nv_(int(reference.rows())), types_(regions.types()) {
  if (options.keys < 2)
    throw InvalidArgument("region distances: keys must be >= 2 (got " + std::to_string(options.keys) + ")");
  if (nv_ < 2 || !reference.allFinite())
    throw InvalidArgument("region distances: the reference needs >= 2 finite vertices (has " +
                          std::to_string(nv_) + ")");
  const std::vector<int>& vreg = regions.vertex_region();
  if (int(vreg.size()) != nv_)
    throw InvalidArgument("region distances: the regions are for " + std::to_string(vreg.size()) +
                          " vertices, the reference has " + std::to_string(nv_));
  keys_ = farthest_point_sample(reference, options.keys);
  scale_ = 0.5 * (reference.colwise().maxCoeff() - reference.colwise().minCoeff()).maxCoeff();
  if (!(scale_ > 0)) scale_ = 1;
  const int n = int(keys_.size());
  std::vector<std::vector<int>> by_type(static_cast<size_t>(types_));
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const int a = vreg[size_t(keys_[size_t(i)])], b = vreg[size_t(keys_[size_t(j)])];
      if (a == b && (reference.row(keys_[size_t(i)]) - reference.row(keys_[size_t(j)])).squaredNorm() == 0)
        continue;
      auto& v = by_type[size_t(regions.type_index(a, b))];
      v.push_back(i);
      v.push_back(j);
    }
  start_.assign(size_t(types_) + 1, 0);
  same_.assign(size_t(types_), 0);
  for (int t = 0; t < types_; ++t) {
    const ContactTypePair p = contact_type_pair(regions.regions(), t);
    same_[size_t(t)] = p.a == p.b;
    const auto& v = by_type[size_t(t)];
    for (size_t k = 0; k < v.size(); k += 2) {
      const int i = v[k], j = v[k + 1];
      pair_i_.push_back(i);
      pair_j_.push_back(j);
      inv_ref_.push_back(p.a == p.b ? 1.0 / (reference.row(keys_[size_t(i)]) - reference.row(keys_[size_t(j)])).norm()
                                    : 1.0);
    }
    start_[size_t(t) + 1] = int(pair_i_.size());
  }
}

void RegionDistances::distances(const Vertices& V, double* out) const {
  const std::vector<double> x = sampled_coordinates(V, keys_, nv_, "region distances");
  for (int t = 0; t < types_; ++t) {
    double best = std::numeric_limits<double>::infinity();
    for (int k = start_[size_t(t)]; k < start_[size_t(t) + 1]; ++k) {
      const double* p = &x[size_t(3 * pair_i_[size_t(k)])];
      const double* q = &x[size_t(3 * pair_j_[size_t(k)])];
      const double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
      const double d2 = (dx * dx + dy * dy + dz * dz) * inv_ref_[size_t(k)] * inv_ref_[size_t(k)];
      best = std::min(best, d2);
    }
    out[t] = std::sqrt(best);
  }
}

void RegionDistances::targets(const Vertices& V, float* out) const {
  std::vector<double> d(static_cast<size_t>(types_));
  distances(V, d.data());
  for (int t = 0; t < types_; ++t) {
    const double x = same_[size_t(t)] ? d[size_t(t)] : d[size_t(t)] / scale_;
    out[t] = float(std::log(std::min(x, 1.0) + 0.01));
  }
}

}  // namespace lcol
