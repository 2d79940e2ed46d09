#include "collision/clearance.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "mesh/errors.h"

namespace lcol {

void check_clearance_options(const ClearanceOptions& options, const std::string& context) {
  if (options.points < 2 || !(options.exclusion >= 0) || !std::isfinite(options.exclusion))
    throw InvalidArgument(context + ": clearance needs points >= 2 and a finite exclusion >= 0 (got " +
                          std::to_string(options.points) + ", " + std::to_string(options.exclusion) + ")");
}

std::vector<int> farthest_point_sample(const Vertices& reference, int n) {
  const int nv = int(reference.rows());
  const int P = std::min(n, nv);
  std::vector<int> points;
  if (P <= 0) return points;
  std::vector<double> d(size_t(nv), std::numeric_limits<double>::infinity());
  points.reserve(size_t(P));
  int next = 0;
  for (int k = 0; k < P; ++k) {
    points.push_back(next);
    const Eigen::RowVector3d p = reference.row(next);
    int best = -1;
    double bd = -1;
    for (int v = 0; v < nv; ++v) {
      d[size_t(v)] = std::min(d[size_t(v)], (reference.row(v) - p).squaredNorm());
      if (d[size_t(v)] > bd) bd = d[size_t(v)], best = v;  // strict >: ties to the lower index
    }
    if (bd <= 0) break;  // every remaining vertex coincides with a chosen one
    next = best;
  }
  return points;
}

std::vector<double> sampled_coordinates(const Vertices& V, const std::vector<int>& points, int num_vertices,
                                        const std::string& what) {
  if (V.rows() != num_vertices)
    throw TopologyError(what + ": pose has " + std::to_string(V.rows()) + " vertices, expected " +
                        std::to_string(num_vertices));
  const int n = int(points.size());
  std::vector<double> x(size_t(3 * n));
  for (int a = 0; a < n; ++a)
    for (int c = 0; c < 3; ++c) {
      const double v = V(points[size_t(a)], c);
      if (!std::isfinite(v))
        throw InvalidArgument(what + ": vertex " + std::to_string(points[size_t(a)]) + " is not finite");
      x[size_t(3 * a + c)] = v;
    }
  return x;
}

ClearanceEvaluator::ClearanceEvaluator(const Vertices& reference, ClearanceOptions options)
    : options_(options), nv_(int(reference.rows())) {
  check_clearance_options(options, "clearance");
  if (nv_ < 2) throw InvalidArgument("clearance: the reference has " + std::to_string(nv_) + " vertices, need 2");
  if (!reference.allFinite()) throw InvalidArgument("clearance: the reference has non-finite coordinates");
  points_ = farthest_point_sample(reference, options.points);
  const double h = (reference.colwise().maxCoeff() - reference.colwise().minCoeff()).maxCoeff();
  const double r2 = (options.exclusion * h) * (options.exclusion * h);
  const int n = int(points_.size());
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b)
      if ((reference.row(points_[size_t(a)]) - reference.row(points_[size_t(b)])).squaredNorm() > r2) {
        pair_i_.push_back(a);
        pair_j_.push_back(b);
      }
  if (pair_i_.empty())
    throw InvalidArgument("clearance: no pair of sampled vertices is farther apart than exclusion " +
                          std::to_string(options.exclusion) + " x the reference's extent");
}

double ClearanceEvaluator::clearance(const Vertices& V) const {
  const std::vector<double> x = sampled_coordinates(V, points_, nv_, "clearance");
  double best = std::numeric_limits<double>::infinity();
  const size_t m = pair_i_.size();
  for (size_t k = 0; k < m; ++k) {
    const double* p = &x[size_t(3 * pair_i_[k])];
    const double* q = &x[size_t(3 * pair_j_[k])];
    const double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
    best = std::min(best, dx * dx + dy * dy + dz * dz);
  }
  return std::sqrt(best);
}

}  // namespace lcol
