// MakeHuman skeleton (.mhskel) and skin weights (.mhw); see skeleton.h.
#include "body/skeleton.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>

#include "mesh/errors.h"
#include "mesh/input_file.h"
#include "mesh/json_file.h"

namespace lcol {

using json = nlohmann::json;

namespace {

[[noreturn]] void bad(const std::string& path, const std::string& detail) {
  throw ParseError(path, 0, detail);
}

// Orthonormal rest frame: y along head->tail, x = plane normal made orthogonal to y.
Eigen::Matrix3d make_frame(const Vec3& head, const Vec3& tail, const Vec3& normal,
                           const Vec3& fallback_x) {
  Vec3 y = tail - head;
  const double len = y.norm();
  y = len > 0 ? Vec3(y / len) : Vec3(0, 1, 0);
  auto ortho = [&](const Vec3& n) -> Vec3 {
    const Vec3 x = n - n.dot(y) * y;
    const double l = x.norm();
    return l > 1e-6 * std::max(1.0, n.norm()) ? Vec3(x / l) : Vec3::Zero();
  };
  Vec3 x = normal.norm() > 0 ? ortho(normal.normalized()) : Vec3::Zero();
  if (x.isZero()) x = ortho(fallback_x);
  if (x.isZero()) x = ortho(Vec3(1, 0, 0));
  if (x.isZero()) x = ortho(Vec3(0, 0, 1));
  const Vec3 z = x.cross(y);
  Eigen::Matrix3d m;
  m.col(0) = x;
  m.col(1) = y;
  m.col(2) = z.normalized();
  return m;
}

}  // namespace

int Skeleton::find(const std::string& name) const {
  auto it = by_name_.find(name);
  return it == by_name_.end() ? -1 : it->second;
}

int Skeleton::index(const std::string& name) const {
  const int i = find(name);
  if (i < 0) throw InvalidArgument("skeleton has no bone '" + name + "'");
  return i;
}

bool Skeleton::is_descendant(int b, int ancestor) const {
  while (b >= 0) {
    if (b == ancestor) return true;
    b = bones_[size_t(b)].parent;
  }
  return false;
}

Skeleton Skeleton::from_mhskel(const std::string& path, const Vertices& base) {
  const json j = read_json_file(path);
  if (!j.is_object()) bad(path, "expected a JSON object at the top level");
  for (const char* key : {"bones", "joints"})
    if (!j.contains(key) || !j[key].is_object())
      bad(path, std::string("expected an object '") + key + "'");

  // Joints: mean of base-mesh vertices.
  std::map<std::string, Vec3> joints;
  for (const auto& [name, list] : j["joints"].items()) {
    if (!list.is_array() || list.empty())
      bad(path, "joint '" + name + "': expected a non-empty array of vertex indices");
    Vec3 sum = Vec3::Zero();
    for (const auto& v : list) {
      if (!v.is_number_integer())
        bad(path, "joint '" + name + "': vertex index is not an integer");
      const std::int64_t i = v.get<std::int64_t>();
      if (i < 0 || i >= base.rows())
        bad(path, "joint '" + name + "': vertex " + std::to_string(i) + " outside the base mesh (" +
                      std::to_string(base.rows()) + " vertices)");
      sum += base.row(i).transpose();
    }
    joints[name] = sum / double(list.size());
  }
  auto joint = [&](const std::string& bone, const json& v, const char* what) -> Vec3 {
    if (!v.is_string()) bad(path, "bone '" + bone + "': '" + what + "' is not a joint name");
    auto it = joints.find(v.get<std::string>());
    if (it == joints.end())
      bad(path, "bone '" + bone + "': unknown joint '" + v.get<std::string>() + "'");
    return it->second;
  };
  const json planes = j.contains("planes") && j["planes"].is_object() ? j["planes"] : json::object();

  struct Raw {
    std::string name, parent;
    Vec3 head, tail, normal;
  };
  std::vector<Raw> raw;
  std::map<std::string, size_t> raw_index;
  for (const auto& [name, b] : j["bones"].items()) {
    if (!b.is_object()) bad(path, "bone '" + name + "': expected an object");
    if (!b.contains("head") || !b.contains("tail"))
      bad(path, "bone '" + name + "': missing 'head' or 'tail'");
    Raw r;
    r.name = name;
    if (b.contains("parent") && !b["parent"].is_null()) {
      if (!b["parent"].is_string()) bad(path, "bone '" + name + "': 'parent' is not a string");
      r.parent = b["parent"].get<std::string>();
    }
    r.head = joint(name, b["head"], "head");
    r.tail = joint(name, b["tail"], "tail");
    r.normal = Vec3::Zero();
    if (b.contains("rotation_plane") && b["rotation_plane"].is_string()) {
      const std::string pn = b["rotation_plane"].get<std::string>();
      if (planes.contains(pn)) {
        const json& p = planes[pn];
        if (!p.is_array() || p.size() != 3)
          bad(path, "plane '" + pn + "': expected three joint names");
        const Vec3 p1 = joint(name, p[0], "plane"), p2 = joint(name, p[1], "plane"),
                   p3 = joint(name, p[2], "plane");
        r.normal = (p2 - p1).cross(p3 - p2);
      }
    }
    raw_index[name] = raw.size();
    raw.push_back(std::move(r));
  }
  if (raw.empty()) bad(path, "no bones");

  // Parent-before-child order: depth-first from the roots, children in name order (the JSON
  // object is already sorted by name), so the order is independent of the file's key order.
  std::vector<std::vector<size_t>> children(raw.size());
  std::vector<size_t> roots;
  for (size_t i = 0; i < raw.size(); ++i) {
    if (raw[i].parent.empty()) {
      roots.push_back(i);
      continue;
    }
    auto it = raw_index.find(raw[i].parent);
    if (it == raw_index.end())
      bad(path, "bone '" + raw[i].name + "': unknown parent '" + raw[i].parent + "'");
    children[it->second].push_back(i);
  }
  Skeleton s;
  std::vector<int> placed(raw.size(), -1);
  std::vector<size_t> stack(roots.rbegin(), roots.rend());
  while (!stack.empty()) {
    const size_t i = stack.back();
    stack.pop_back();
    Bone bone;
    bone.name = raw[i].name;
    bone.parent = raw[i].parent.empty() ? -1 : placed[raw_index[raw[i].parent]];
    bone.head = raw[i].head;
    bone.tail = raw[i].tail;
    const Vec3 fallback =
        bone.parent >= 0 ? Vec3(s.bones_[size_t(bone.parent)].frame.col(0)) : Vec3(1, 0, 0);
    bone.frame = make_frame(bone.head, bone.tail, raw[i].normal, fallback);
    placed[i] = int(s.bones_.size());
    s.by_name_[bone.name] = placed[i];
    s.bones_.push_back(std::move(bone));
    for (auto c = children[i].rbegin(); c != children[i].rend(); ++c) stack.push_back(*c);
  }
  if (s.bones_.size() != raw.size()) bad(path, "the bone hierarchy has a cycle");
  return s;
}

double SkinWeights::weight_on(int v, const std::vector<bool>& in_set) const {
  double w = 0;
  for (int k = offset[size_t(v)]; k < offset[size_t(v) + 1]; ++k)
    if (in_set[size_t(bone[size_t(k)])]) w += weight[size_t(k)];
  return w;
}

SkinWeights SkinWeights::from_lists(int num_bones,
                                    const std::vector<std::vector<std::pair<int, double>>>& lists,
                                    int max_influences) {
  SkinWeights w;
  w.num_vertices = int(lists.size());
  w.num_bones = num_bones;
  w.offset.assign(lists.size() + 1, 0);
  std::vector<std::pair<int, double>> l;
  for (size_t v = 0; v < lists.size(); ++v) {
    l.clear();
    for (auto [b, x] : lists[v]) {
      if (b < 0 || b >= num_bones)
        throw InvalidArgument("skin weight on bone " + std::to_string(b) + " out of range");
      if (x > 0 && std::isfinite(x)) l.emplace_back(b, x);
    }
    std::sort(l.begin(), l.end());
    size_t n = 0;  // merge duplicate bones
    for (size_t k = 0; k < l.size(); ++k) {
      if (n > 0 && l[n - 1].first == l[k].first)
        l[n - 1].second += l[k].second;
      else
        l[n++] = l[k];
    }
    l.resize(n);
    if (max_influences > 0 && int(l.size()) > max_influences) {
      std::stable_sort(l.begin(), l.end(),
                       [](const auto& a, const auto& b) { return a.second > b.second; });
      l.resize(size_t(max_influences));
      std::sort(l.begin(), l.end());
    }
    double sum = 0;
    for (auto& e : l) sum += e.second;
    if (l.empty() || !(sum > 0))
      throw InvalidArgument("vertex " + std::to_string(v) + " has no skin weight");
    for (auto& e : l) {
      w.bone.push_back(e.first);
      w.weight.push_back(e.second / sum);
    }
    w.offset[v + 1] = int(w.bone.size());
  }
  return w;
}

SkinWeights read_mhw(const std::string& path, const Skeleton& skeleton, int num_vertices) {
  const json j = read_json_file(path);
  if (!j.is_object() || !j.contains("weights") || !j["weights"].is_object())
    bad(path, "expected an object with an object 'weights'");
  std::vector<std::vector<std::pair<int, double>>> lists(size_t(std::max(num_vertices, 0)));
  for (const auto& [name, list] : j["weights"].items()) {
    if (!list.is_array()) bad(path, "bone '" + name + "': expected an array of [vertex, weight]");
    const int b = skeleton.find(name);
    for (const auto& e : list) {
      if (!e.is_array() || e.size() != 2 || !e[0].is_number_integer() || !e[1].is_number())
        bad(path, "bone '" + name + "': expected [vertex, weight] pairs");
      const std::int64_t v = e[0].get<std::int64_t>();
      const double x = e[1].get<double>();
      if (v < 0) bad(path, "bone '" + name + "': negative vertex index " + std::to_string(v));
      if (!std::isfinite(x) || x < 0)
        bad(path, "bone '" + name + "': weight " + std::to_string(x) + " of vertex " +
                      std::to_string(v) + " is negative or not finite");
      if (b < 0 || v >= num_vertices || x == 0) continue;
      lists[size_t(v)].emplace_back(b, x);
    }
  }
  for (size_t v = 0; v < lists.size(); ++v)
    if (lists[v].empty())
      bad(path, "vertex " + std::to_string(v) + " has no weight on any bone of the skeleton");
  return SkinWeights::from_lists(skeleton.num_bones(), lists);
}

Vertices read_obj_vertex_positions(const std::string& path) {
  const std::string text = read_input_file(path);
  std::vector<double> xyz;
  std::int64_t line = 0;
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    ++line;
    const char* b = text.data() + pos;
    const char* e = text.data() + end;
    pos = end + 1;
    if (e - b < 2 || b[0] != 'v' || (b[1] != ' ' && b[1] != '\t')) continue;
    const char* p = b + 2;
    for (int k = 0; k < 3; ++k) {
      while (p < e && (*p == ' ' || *p == '\t')) ++p;
      double x = 0;
      auto r = std::from_chars(p, e, x);
      if (r.ec != std::errc() || !std::isfinite(x))
        throw ParseError(path, line, "expected 3 finite vertex coordinates");
      p = r.ptr;
      xyz.push_back(x);
    }
  }
  if (xyz.empty()) throw ParseError(path, 0, "no vertices ('v' lines)");
  Vertices V(Eigen::Index(xyz.size() / 3), 3);
  std::copy(xyz.begin(), xyz.end(), V.data());
  return V;
}

}  // namespace lcol
