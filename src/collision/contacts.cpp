#include "collision/contacts.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <queue>
#include <string>
#include <utility>

#include "mesh/errors.h"

namespace lcol {

ContactRegions::ContactRegions(const Vertices& reference, const Faces& F, int regions)
    : regions_(regions) {
  const int nv = int(reference.rows());
  if (regions < 1 || regions > nv)
    throw InvalidArgument("contact regions: need 1 <= R <= #V (" + std::to_string(nv) + "), got " +
                          std::to_string(regions));
  if (!reference.allFinite()) throw InvalidArgument("contact regions: the reference has non-finite coordinates");
  if (F.rows() > 0 && (F.minCoeff() < 0 || F.maxCoeff() >= nv))
    throw InvalidArgument("contact regions: a face index is outside [0, " + std::to_string(nv) + ")");
  // Undirected edge lists (duplicates are harmless for Dijkstra).
  std::vector<std::vector<std::pair<int, double>>> nbr{size_t(nv)};
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int e = 0; e < 3; ++e) {
      const int a = F(f, e), b = F(f, (e + 1) % 3);
      const double w = (reference.row(a) - reference.row(b)).norm();
      nbr[size_t(a)].push_back({b, w});
      nbr[size_t(b)].push_back({a, w});
    }
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> best(size_t(nv), inf), d(size_t(nv), inf);
  vertex_region_.assign(size_t(nv), 0);
  using Item = std::pair<double, int>;
  int next = 0;
  for (int k = 0; k < regions; ++k) {
    seeds_.push_back(next);
    std::fill(d.begin(), d.end(), inf);
    d[size_t(next)] = 0;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> q;
    q.push({0.0, next});
    while (!q.empty()) {
      const auto [dv, v] = q.top();
      q.pop();
      if (dv > d[size_t(v)]) continue;
      for (const auto& [u, w] : nbr[size_t(v)])
        if (dv + w < d[size_t(u)]) {
          d[size_t(u)] = dv + w;
          q.push({d[size_t(u)], u});
        }
    }
    // Strictly nearer than every earlier seed: ties stay with the earlier one.
    for (int v = 0; v < nv; ++v)
      if (d[size_t(v)] < best[size_t(v)]) best[size_t(v)] = d[size_t(v)], vertex_region_[size_t(v)] = k;
    // Next seed: the farthest vertex from all seeds so far (inf first), ties to the lower index.
    double bd = -1;
    for (int v = 0; v < nv; ++v)
      if (best[size_t(v)] > bd) bd = best[size_t(v)], next = v;
    if (k + 1 < regions && bd <= 0)
      throw InvalidArgument("contact regions: only " + std::to_string(k + 1) +
                            " distinct seeds exist (coincident vertices), asked for " + std::to_string(regions));
  }
  face_region_.resize(size_t(F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f) face_region_[size_t(f)] = vertex_region_[size_t(F(f, 0))];
}

int ContactRegions::type_index(int a, int b) const {
  if (a < 0 || b < 0 || a >= regions_ || b >= regions_)
    throw InvalidArgument("contact regions: region pair (" + std::to_string(a) + ", " + std::to_string(b) +
                          ") outside [0, " + std::to_string(regions_) + ")");
  if (a > b) std::swap(a, b);
  return a * regions_ - a * (a - 1) / 2 + (b - a);
}

ContactTypePair contact_type_pair(int regions, int t) {
  if (regions < 1 || t < 0 || t >= contact_types(regions))
    throw InvalidArgument("contact types: type " + std::to_string(t) + " outside [0, " +
                          std::to_string(regions < 1 ? 0 : contact_types(regions)) + ") of " +
                          std::to_string(regions) + " regions");
  int a = 0;
  while (t >= regions - a) t -= regions - a++;  // row a of the upper triangle has R - a types
  return {a, a + t};
}

std::vector<int> most_missed_types(const std::vector<std::int64_t>& positives,
                                   const std::vector<std::int64_t>& hits, int n) {
  if (positives.size() != hits.size() || n < 0)
    throw InvalidArgument("contact types: " + std::to_string(positives.size()) + " positives and " +
                          std::to_string(hits.size()) + " hits, n = " + std::to_string(n));
  std::vector<int> t;
  for (size_t i = 0; i < positives.size(); ++i)
    if (positives[i] - hits[i] > 0) t.push_back(int(i));
  auto missed = [&](int i) { return positives[size_t(i)] - hits[size_t(i)]; };
  std::stable_sort(t.begin(), t.end(), [&](int a, int b) { return missed(a) > missed(b); });
  if (t.size() > size_t(n)) t.resize(size_t(n));
  return t;
}

void ContactRegions::mark(const CollisionResult& result, std::uint8_t* row) const {
  std::memset(row, 0, size_t(row_bytes()));
  const int nf = int(face_region_.size());
  for (const auto& p : result.pairs) {
    if (p[0] < 0 || p[1] < 0 || p[0] >= nf || p[1] >= nf)
      throw InvalidArgument("contact regions: pair (" + std::to_string(p[0]) + ", " + std::to_string(p[1]) +
                            ") outside the " + std::to_string(nf) + " faces");
    const int t = type_index(face_region_[size_t(p[0])], face_region_[size_t(p[1])]);
    row[t >> 3] = std::uint8_t(row[t >> 3] | (1u << (t & 7)));
  }
}

}  // namespace lcol
