// The offline HTML report of a run folder; see html_report.h.
#include "report/html_report.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "collision/contacts.h"
#include "collision/self_collision.h"
#include "mesh/errors.h"
#include "mesh/input_file.h"
#include "mesh/hash.h"
#include "mesh/json_file.h"
#include "mesh/share_dir.h"
#include "mesh/io.h"
#include "report/plots.h"
#include "report/report_assets.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace lcol {

// ======================================================================================
// base64, PLY colours
// ======================================================================================

std::string base64(const void* data, size_t bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((bytes + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes; i += 3) {
    const unsigned v = (unsigned(p[i]) << 16) | (unsigned(p[i + 1]) << 8) | p[i + 2];
    out += kAlphabet[v >> 18];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes) {
    const unsigned v = (unsigned(p[i]) << 16) | (i + 1 < bytes ? unsigned(p[i + 1]) << 8 : 0u);
    out += kAlphabet[v >> 18];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

namespace {

std::string read_file(const std::string& path) { return read_input_file(path); }

struct PlyProperty {
  std::string name, type;   // scalar type, or the item type of a list
  std::string count_type;   // non-empty for a list
};
struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> props;
};

int ply_type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}
bool ply_float_type(const std::string& t) {
  return t == "float" || t == "float32" || t == "double" || t == "float64";
}

double ply_read_binary(const std::string& t, const unsigned char* p) {
  auto get = [&](auto v) {
    std::memcpy(&v, p, sizeof v);
    return double(v);
  };
  if (t == "char" || t == "int8") return get(std::int8_t());
  if (t == "uchar" || t == "uint8") return get(std::uint8_t());
  if (t == "short" || t == "int16") return get(std::int16_t());
  if (t == "ushort" || t == "uint16") return get(std::uint16_t());
  if (t == "int" || t == "int32") return get(std::int32_t());
  if (t == "uint" || t == "uint32") return get(std::uint32_t());
  if (t == "float" || t == "float32") return get(float());
  return get(double());
}

unsigned char colour_byte(double v, bool is_float) {
  if (!std::isfinite(v)) return 0;
  if (is_float) v *= 255.0;
  return (unsigned char)std::lround(std::clamp(v, 0.0, 255.0));
}

}  // namespace

ColouredMesh read_ply_coloured(const std::string& path) {
  ColouredMesh out;
  {
    TriMesh m = read_ply(path);  // geometry, validated (counts against the file size, indices)
    out.V = std::move(m.V);
    out.F = std::move(m.F);
  }
  const std::string data = read_file(path);
  const size_t end = data.find("end_header");
  if (end == std::string::npos) throw ParseError(path, 0, "no end_header");
  size_t body = data.find('\n', end);
  if (body == std::string::npos) throw ParseError(path, 0, "nothing after end_header");
  ++body;
  std::istringstream header(data.substr(0, end));
  std::string line, format;
  std::vector<PlyElement> elements;
  while (std::getline(header, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      ls >> format;
    } else if (word == "element") {
      PlyElement e;
      ls >> e.name >> e.count;
      elements.push_back(e);
    } else if (word == "property" && !elements.empty()) {
      PlyProperty p;
      ls >> p.type;
      if (p.type == "list") {
        ls >> p.count_type >> p.type;
      }
      ls >> p.name;
      elements.back().props.push_back(p);
    }
  }
  const PlyElement* vertex = nullptr;
  size_t vertex_index = 0;
  for (size_t i = 0; i < elements.size(); ++i)
    if (elements[i].name == "vertex") {
      vertex = &elements[i];
      vertex_index = i;
      break;
    }
  if (!vertex) return out;
  int channel[3] = {-1, -1, -1};
  const char* names[3][3] = {{"red", "r", "diffuse_red"}, {"green", "g", "diffuse_green"},
                             {"blue", "b", "diffuse_blue"}};
  for (size_t j = 0; j < vertex->props.size(); ++j)
    for (int c = 0; c < 3; ++c)
      for (const char* n : names[c])
        if (vertex->props[j].name == n && vertex->props[j].count_type.empty()) channel[c] = int(j);
  if (channel[0] < 0 || channel[1] < 0 || channel[2] < 0) return out;
  if (vertex->count != out.V.rows())
    throw ParseError(path, 0, "vertex count disagrees with the geometry");
  out.colours.resize(size_t(vertex->count));

  if (format == "ascii") {
    // One element item per line; header lines + 1 is the first data line.
    long long line_no = 1;
    for (char ch : data.substr(0, body)) line_no += ch == '\n';
    std::istringstream in(data.substr(body));
    for (size_t e = 0; e < vertex_index; ++e)
      for (long long i = 0; i < elements[e].count; ++i, ++line_no) std::getline(in, line);
    for (long long i = 0; i < vertex->count; ++i, ++line_no) {
      if (!std::getline(in, line)) throw ParseError(path, line_no, "truncated vertex colours");
      std::istringstream ls(line);
      std::vector<double> values;
      for (const PlyProperty& p : vertex->props) {
        double v = 0;
        int items = 1;
        if (!p.count_type.empty()) {
          if (!(ls >> items) || items < 0) throw ParseError(path, line_no, "bad list count");
          for (int k = 0; k < items; ++k) ls >> v;
          values.push_back(0);
          continue;
        }
        if (!(ls >> v)) throw ParseError(path, line_no, "expected " + p.name);
        values.push_back(v);
      }
      for (int c = 0; c < 3; ++c)
        out.colours[size_t(i)][c] =
            colour_byte(values[size_t(channel[c])], ply_float_type(vertex->props[size_t(channel[c])].type));
    }
    return out;
  }
  if (format != "binary_little_endian") throw ParseError(path, 0, "unsupported PLY format " + format);
  const auto* p = reinterpret_cast<const unsigned char*>(data.data());
  size_t pos = body;
  auto need = [&](size_t n) {
    if (pos + n > data.size()) throw ParseError(path, 0, "truncated binary data");
  };
  auto skip_item = [&](const PlyElement& e, std::vector<double>* values) {
    for (const PlyProperty& pr : e.props) {
      const int size = ply_type_size(pr.type);
      if (!size) throw ParseError(path, 0, "unknown property type " + pr.type);
      if (pr.count_type.empty()) {
        need(size_t(size));
        if (values) values->push_back(ply_read_binary(pr.type, p + pos));
        pos += size_t(size);
      } else {
        const int cs = ply_type_size(pr.count_type);
        if (!cs) throw ParseError(path, 0, "unknown list count type " + pr.count_type);
        need(size_t(cs));
        const double n = ply_read_binary(pr.count_type, p + pos);
        pos += size_t(cs);
        if (!(n >= 0) || n > double(data.size())) throw ParseError(path, 0, "bad list count");
        need(size_t(n) * size_t(size));
        pos += size_t(n) * size_t(size);
        if (values) values->push_back(0);
      }
    }
  };
  for (size_t e = 0; e < vertex_index; ++e)
    for (long long i = 0; i < elements[e].count; ++i) skip_item(elements[e], nullptr);
  std::vector<double> values;
  for (long long i = 0; i < vertex->count; ++i) {
    values.clear();
    skip_item(*vertex, &values);
    for (int c = 0; c < 3; ++c)
      out.colours[size_t(i)][c] =
          colour_byte(values[size_t(channel[c])], ply_float_type(vertex->props[size_t(channel[c])].type));
  }
  return out;
}

// ======================================================================================
// The report
// ======================================================================================

namespace {

// ---- JSON input ------------------------------------------------------------------------

json load_json(const std::string& path) { return parse_json_text(read_file(path), path); }

// A number at key (NaN when absent or null); a non-number is a ParseError.
double num(const json& j, const char* key, const std::string& file) {
  if (!j.is_object()) return NAN;
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return NAN;
  if (it->is_boolean()) return it->get<bool>() ? 1.0 : 0.0;
  if (!it->is_number()) throw ParseError(file, 0, std::string("\"") + key + "\" is not a number");
  return it->get<double>();
}
// j[key] when it is an object, else an empty object (never a copy).
const json& member(const json& j, const char* key) {
  static const json kEmpty = json::object();
  if (!j.is_object()) return kEmpty;
  const auto it = j.find(key);
  return it != j.end() && it->is_object() ? *it : kEmpty;
}
std::string str(const json& j, const char* key) {
  if (!j.is_object()) return "";
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return "";
  if (it->is_string()) return it->get<std::string>();
  return it->dump();
}
void expect_object(const json& j, const std::string& file) {
  if (!j.is_object()) throw ParseError(file, 0, "expected a JSON object at the top level");
}

// ---- HTML helpers ------------------------------------------------------------------------

std::string esc(const std::string& s) {
  std::string o;
  o.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&#39;"; break;
      default: o += c;
    }
  }
  return o;
}

const char* kDash = "&mdash;";

std::string fmt_g(double x, int sig = 3) {
  if (!std::isfinite(x)) return kDash;
  char b[64];
  if (x != 0 && (std::fabs(x) < 1e-3 || std::fabs(x) >= 1e6)) {
    std::snprintf(b, sizeof b, "%.*e", sig - 1, x);
    // 6.72e-04 -> 6.72e-4
    std::string s(b);
    const size_t e = s.find('e');
    if (e != std::string::npos) {
      std::string mant = s.substr(0, e), ex = s.substr(e + 1);
      const bool neg = ex[0] == '-';
      size_t k = (ex[0] == '-' || ex[0] == '+') ? 1 : 0;
      while (k + 1 < ex.size() && ex[k] == '0') ++k;
      s = mant + "&times;10<sup>" + (neg ? "&minus;" : "") + ex.substr(k) + "</sup>";
    }
    return s;
  }
  std::snprintf(b, sizeof b, "%.*g", sig, x);
  return b;
}
std::string fmt_pct(double share, int decimals = 1) {
  if (!std::isfinite(share)) return kDash;
  char b[64];
  std::snprintf(b, sizeof b, "%.*f%%", decimals, 100 * share);
  return b;
}
std::string fmt_int(double x) {
  if (!std::isfinite(x)) return kDash;
  char b[64];
  std::snprintf(b, sizeof b, "%.0f", x);
  std::string s = b, o;
  // thin-space thousands separators
  const bool neg = !s.empty() && s[0] == '-';
  if (neg) s = s.substr(1);
  for (size_t i = 0; i < s.size(); ++i) {
    if (i && (s.size() - i) % 3 == 0) o += "&#8201;";
    o += s[i];
  }
  return (neg ? "-" : "") + o;
}
std::string fmt_s(double seconds) {
  if (!std::isfinite(seconds)) return kDash;
  char b[64];
  if (seconds < 1) std::snprintf(b, sizeof b, "%.3g ms", 1e3 * seconds);
  else if (seconds < 120) std::snprintf(b, sizeof b, "%.3g s", seconds);
  else std::snprintf(b, sizeof b, "%.0fm %02.0fs", std::floor(seconds / 60), std::fmod(seconds, 60));
  return b;
}
std::string fmt_x(double x) {
  if (!std::isfinite(x)) return kDash;
  char b[64];
  std::snprintf(b, sizeof b, x >= 100 ? "%.0f&times;" : "%.3g&times;", x);
  return b;
}

// A key figure card.
std::string card(const std::string& value, const std::string& label, const std::string& note = "") {
  return "<div class=\"card\"><div class=\"value\">" + value + "</div><div class=\"label\">" +
         label + "</div>" + (note.empty() ? "" : "<div class=\"note\">" + note + "</div>") + "</div>";
}

std::string missing_note(const std::string& what) {
  return "<p class=\"missing\">Not in this run: <code>" + esc(what) + "</code>.</p>";
}

// The SVG file as an <img> of a data: URL, or empty when it holds no <svg> element. Never
// pasted into the page: an image's scripts do not run and it loads nothing, so a run folder's
// SVG cannot act in the report (a <script> in it ran when the document was inlined).
std::string inline_svg(const std::string& path) {
  const std::string s = read_file(path);
  if (s.find("<svg") == std::string::npos || s.rfind("</svg>") == std::string::npos) return "";
  return "<img class=\"fig\" alt=\"" + esc(fs::path(path).filename().string()) +
         "\" src=\"data:image/svg+xml;base64," + base64(s.data(), s.size()) + "\">";
}

// ---- run contents ------------------------------------------------------------------------

struct ActiveRun {  // one `lcollision active` state file
  std::string file, name;
  json state;
};
struct UniformBaseline {  // `lcollision evaluate --json` of a uniformly trained detector
  double labels = 0;
  std::string file;
  json eval;
};

struct Run {
  std::string dir;
  std::vector<std::string> found, missing;
  json run, evaluate, tables, bench, summary, poses;
  bool has_run = false, has_eval = false, has_tables = false, has_bench = false,
       has_summary = false, has_poses = false;
  std::string fig4, fig5;
  std::string fig_sequence;  // resolve/fig_sequence.svg of a `resolve --sequence` run (optional)
  std::vector<ActiveRun> active;
  std::vector<UniformBaseline> uniform;

  std::string path(const std::string& rel) const { return (fs::path(dir) / rel).string(); }
  bool exists(const std::string& rel) const {
    std::error_code ec;
    return fs::is_regular_file(path(rel), ec);
  }
  // Loads an optional JSON file; records it as found or missing.
  bool load(const std::string& rel, json& into) {
    if (!exists(rel)) {
      missing.push_back(rel);
      return false;
    }
    into = load_json(path(rel));
    found.push_back(rel);
    return true;
  }
};

// ---- 3D data -----------------------------------------------------------------------------

struct Topology {
  Faces F;
  Vertices reference;
  std::unique_ptr<SelfCollisionDetector> detector;
};

int topology_of(std::vector<Topology>& topos, const Faces& F, const Vertices& V) {
  for (size_t i = 0; i < topos.size(); ++i)
    if (topos[i].F.rows() == F.rows() && topos[i].F == F && topos[i].reference.rows() == V.rows())
      return int(i);
  Topology t;
  t.F = F;
  t.reference = V;
  topos.push_back(std::move(t));
  return int(topos.size()) - 1;
}

std::string positions_b64(const Vertices& V) {
  std::vector<float> f(size_t(V.rows()) * 3);
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (int k = 0; k < 3; ++k) f[size_t(i) * 3 + size_t(k)] = float(V(i, k));
  return base64(f.data(), f.size() * sizeof(float));
}
std::string faces_b64(const Faces& F) {
  std::vector<std::uint32_t> f(size_t(F.rows()) * 3);
  for (Eigen::Index i = 0; i < F.rows(); ++i)
    for (int k = 0; k < 3; ++k) f[size_t(i) * 3 + size_t(k)] = std::uint32_t(F(i, k));
  return base64(f.data(), f.size() * sizeof(std::uint32_t));
}

// The exact detector's colliding triangles of V (sorted, unique) and the pair count.
json mesh_json(Topology& t, const Vertices& V) {
  if (!t.detector) t.detector = std::make_unique<SelfCollisionDetector>(t.F, t.reference);
  CollisionRequest req;
  req.compute_energy = true;
  const CollisionResult r = t.detector->detect(V, req);
  std::set<std::uint32_t> tris;
  for (const auto& pr : r.pairs) {
    tris.insert(std::uint32_t(pr[0]));
    tris.insert(std::uint32_t(pr[1]));
  }
  const std::vector<std::uint32_t> hits(tris.begin(), tris.end());
  return {{"v", positions_b64(V)},
          {"hits", base64(hits.data(), hits.size() * sizeof(std::uint32_t))},
          {"nhits", hits.size()},
          {"pairs", r.pairs.size()},
          {"energy", r.energy}};
}

struct ShownPose {
  std::string id;
  json stats;  // the poses.json entry (or {})
  int pairs_before = 0, pairs_after = 0;
};

// ---- page sections -------------------------------------------------------------------------

std::string section(const std::string& id, const std::string& title, const std::string& body,
                    const std::string& lead = "") {
  return "<section id=\"" + id + "\"><h2>" + title + "</h2>" +
         (lead.empty() ? "" : "<p class=\"lead\">" + lead + "</p>") + body + "</section>\n";
}

// Paper Table 1 (SCAPE, 5e4 samples): MSE, RANK, CLASSIFY per variant (NaN: not reported).
struct PaperRow {
  const char* variant;
  double mse, rank, classify;
};
const PaperRow kPaperTable1[] = {{"ours", 6.72e-4, 6.5e-3, 0.828},
                                 {"entropy+pd", 5.06e-4, 9.4e-3, 0.811},
                                 {"entropy+rank", NAN, 4.7e-3, 0.807},
                                 {"entropy", NAN, NAN, 0.804},
                                 {"nd", 6.9e-4, 6.7e-3, 0.802}};
const PaperRow* paper_row(const std::string& variant) {
  for (const PaperRow& r : kPaperTable1)
    if (variant == r.variant) return &r;
  return nullptr;
}

std::string vs(const std::string& ours, const std::string& paper) {
  return "<td class=\"num ours\">" + ours + "</td><td class=\"num paper\">" + paper + "</td>";
}

// The contact head's types (evaluate.json "contact_types"): how often each pair of body
// regions touches and how many of those contacts the head names, as two region x region
// heat maps, and the types it misses most. Empty without the head's figures.
std::string contact_types_block(const json& c, const std::string& f, const std::string& region_html) {
  if (c.empty()) return "";
  const double regions = num(c, "regions", f), samples = num(c, "samples", f);
  if (!(regions >= 1 && regions <= 4096) || !(samples >= 0))
    throw ParseError(f, 0, "\"contact_types\" needs \"regions\" in [1, 4096] and \"samples\" >= 0");
  const int R = int(regions), T = contact_types(R);
  auto counts = [&](const char* key) {
    const auto it = c.find(key);
    if (it == c.end() || !it->is_array() || it->size() != size_t(T))
      throw ParseError(f, 0, std::string("\"contact_types\".\"") + key + "\" must hold " + std::to_string(T) +
                                 " counts (R = " + std::to_string(R) + ")");
    std::vector<std::int64_t> v;
    for (const json& x : *it) {
      if (!x.is_number() || !(x.get<double>() >= 0 && x.get<double>() < 9e15))
        throw ParseError(f, 0, std::string("\"contact_types\".\"") + key + "\" must hold counts >= 0");
      v.push_back(std::int64_t(x.get<double>()));
    }
    return v;
  };
  const std::vector<std::int64_t> pi = counts("positives"), qi = counts("predicted"), hi = counts("hits");
  const std::vector<double> pos(pi.begin(), pi.end()), pred(qi.begin(), qi.end()), hit(hi.begin(), hi.end());
  constexpr double kMinCodes = 10;  // recall is shown for types with at least this many codes
  const double nan = NAN;
  std::vector<double> share(size_t(R) * R, nan), recall(size_t(R) * R, nan);
  std::vector<std::string> tip_share(share.size()), tip_recall(share.size());
  double top = 0;
  for (int t = 0; t < T; ++t) {
    const ContactTypePair ab = contact_type_pair(R, t);
    const std::string name = "regions " + std::to_string(ab.a) + " and " + std::to_string(ab.b) + ": ";
    for (const auto& [r, k] : {std::pair<int, int>{ab.a, ab.b}, {ab.b, ab.a}}) {
      const size_t i = size_t(r) * R + size_t(k);
      if (pos[size_t(t)] > 0) {
        share[i] = samples > 0 ? pos[size_t(t)] / samples : nan;
        tip_share[i] = name + fmt_int(pos[size_t(t)]) + " codes (" + fmt_pct(share[i]) + ")";
        top = std::max(top, std::isfinite(share[i]) ? share[i] : 0.0);
      }
      if (pos[size_t(t)] >= kMinCodes) {
        recall[i] = hit[size_t(t)] / pos[size_t(t)];
        tip_recall[i] = name + fmt_pct(recall[i]) + " of " + fmt_int(pos[size_t(t)]) + " found";
      }
    }
  }
  std::string b = "<h3 id=\"contact-types\">Contact types</h3><p class=\"small\">The contact head predicts which pairs of the " +
                  std::to_string(R) + " body regions touch (" + std::to_string(T) +
                  " types; regions are geodesic farthest-point regions of the reference, numbered in seed "
                  "order from vertex 0; a region with itself is a fold inside it). Over (code, type): recall " +
                  fmt_pct(num(c, "recall", f)) + ", precision " + fmt_pct(num(c, "precision", f)) + "; " +
                  fmt_int(num(c, "types_present", f)) + " types occur; the whole set of types is exactly right for " +
                  fmt_pct(num(c, "exact_sets", f)) + " of the codes (" + fmt_pct(num(c, "exact_sets_colliding", f)) +
                  " of those that collide).</p><div class=\"figs\">";
  HeatmapOptions h;
  h.xlabel = h.ylabel = "region";
  h.percent = true;
  h.sqrt_scale = true;
  h.title = "How often each region pair touches";
  h.hi = top > 0 ? top : 1;
  h.tooltips = tip_share;
  b += "<figure>" + heatmap_svg(share, R, R, h) +
       "<figcaption>Share of the evaluated codes in which regions a and b touch (symmetric; "
       "blank: never).</figcaption></figure>";
  h.title = "Share of each contact the head names";
  h.lo = 0, h.hi = 1, h.sqrt_scale = false;
  h.low = "#d73027", h.high = "#4575b4";
  h.tooltips = tip_recall;
  b += "<figure>" + heatmap_svg(recall, R, R, h) +
       "<figcaption>Recall of each type: the share of the codes with it for which the head says so "
       "(blue: found, red: missed; blank: fewer than " + fmt_int(kMinCodes) + " codes).</figcaption></figure></div>";
  // The types with the most missed codes.
  auto missed = [&](int t) { return pos[size_t(t)] - hit[size_t(t)]; };
  std::string rows;
  for (int t : most_missed_types(pi, hi, 8)) {
    const ContactTypePair ab = contact_type_pair(R, t);
    rows += "<tr><th>" + std::to_string(ab.a) + " &ndash; " + std::to_string(ab.b) + "</th><td class=\"num\">" +
            fmt_int(pos[size_t(t)]) + "</td><td class=\"num ours\">" + fmt_int(missed(t)) + "</td><td class=\"num\">" +
            fmt_pct(hit[size_t(t)] / pos[size_t(t)]) + "</td><td class=\"num\">" +
            (pred[size_t(t)] > 0 ? fmt_pct(hit[size_t(t)] / pred[size_t(t)]) : std::string(kDash)) + "</td></tr>";
  }
  if (!rows.empty())
    b += "<table class=\"data narrow\"><thead><tr><th>most missed: regions</th><th>codes</th><th>missed</th>"
         "<th>recall</th><th>precision</th></tr></thead><tbody>" + rows + "</tbody></table>";
  return b + region_html;
}

// REGIONS: the contact regions' block (region_block), or a note, shown with the contact types.
std::string evaluation_section(const Run& run, const std::string& regions) {
  std::string b;
  if (run.has_eval) {
    const json& e = run.evaluate;
    const std::string f = run.path("evaluate.json");
    const std::string variant = str(e, "variant").empty() ? "ours" : str(e, "variant");
    const PaperRow* pr = paper_row(variant);
    const double nan = NAN;
    b += "<div class=\"split\"><div><table class=\"data\"><thead><tr><th>metric</th><th>this run</th>"
         "<th>paper (SCAPE, 5&times;10<sup>4</sup>)</th></tr></thead><tbody>";
    b += "<tr><th>CLASSIFY (accuracy)</th>" + vs(fmt_pct(num(e, "classify", f)), fmt_pct(pr ? pr->classify : nan)) + "</tr>";
    b += "<tr><th>MSE of the energy (normalised)</th>" + vs(fmt_g(num(e, "mse_norm", f)), fmt_g(pr ? pr->mse : nan)) + "</tr>";
    b += "<tr><th>RANK loss</th>" + vs(fmt_g(num(e, "rank", f)), fmt_g(pr ? pr->rank : nan)) + "</tr>";
    b += "<tr><th>false positive rate</th>" + vs(fmt_pct(num(e, "fp_rate", f)), "6.1%<sup>&dagger;</sup>") + "</tr>";
    b += "<tr><th>false negative rate</th>" + vs(fmt_pct(num(e, "fn_rate", f)), "5.7%<sup>&dagger;</sup>") + "</tr>";
    b += "<tr><th>rank accuracy (pairs ordered)</th>" + vs(fmt_pct(num(e, "rank_accuracy", f)), kDash) + "</tr>";
    b += "<tr><th>domain MSE (normalised)</th>" + vs(fmt_g(num(e, "domain_mse_norm", f)), kDash) + "</tr>";
    b += "<tr><th>MSE (raw energy units)</th>" + vs(fmt_g(num(e, "mse", f)), kDash) + "</tr>";
    b += "<tr><th>samples evaluated</th>" + vs(fmt_int(num(e, "samples", f)), "1.5&times;10<sup>4</sup>") + "</tr>";
    b += "<tr><th>colliding share</th>" + vs(fmt_pct(num(e, "collision_share", f)), kDash) + "</tr>";
    if (e.contains("defer") && e["defer"].is_object()) {  // evaluate's cascade band
      const json& d = e["defer"];
      b += "<tr><th>share sent to the exact detector for " + fmt_pct(num(d, "accuracy_target", f)) +
           " accuracy and fn &le; " + fmt_pct(num(d, "fn_target", f)) + "</th>" +
           vs(fmt_pct(num(d, "share", f)), kDash) + "</tr>";
    }
    b += "</tbody></table>";
    if (e.contains("misses") && e["misses"].is_object() && e["misses"].contains("by_energy") &&
        e["misses"]["by_energy"].is_array() && !e["misses"]["by_energy"].empty()) {
      // The false negatives by the depth of the collision they miss (evaluate's misses).
      const json& mi = e["misses"];
      b += "<h3>Missed collisions by depth</h3><table class=\"data narrow\"><thead><tr><th>colliding codes, "
           "by depth norm &radic;energy (mesh units)</th><th>codes</th><th>missed</th></tr></thead><tbody>";
      for (const json& g : mi["by_energy"]) {
        if (!g.is_object()) throw ParseError(f, 0, "\"misses\".\"by_energy\" must hold objects");
        const double lo = num(g, "energy_lo", f), hi = num(g, "energy_hi", f);
        b += "<tr><th>" + fmt_g(std::sqrt(lo), 3) + " &ndash; " + fmt_g(std::sqrt(hi), 3) + "</th><td class=\"num\">" +
             fmt_int(num(g, "colliding", f)) + "</td><td class=\"num ours\">" + fmt_pct(num(g, "fn_rate", f)) + "</td></tr>";
      }
      b += "</tbody></table><p class=\"small\">Depth norm of the missed collisions: median " +
           fmt_g(num(mi, "missed_depth_median", f), 3) + ", deepest " + fmt_g(num(mi, "missed_depth_max", f), 3) +
           " (all colliding codes: median " + fmt_g(num(mi, "depth_median", f), 3) + "); " +
           fmt_pct(num(mi, "missed_single_pair", f)) + " of the misses have a single colliding pair. "
           "The deepest pair's depth d of a pose with n colliding pairs is between &radic;energy / &radic;n and "
           "&radic;energy.</p>";
    }
    b += "<p class=\"small\">Variant <b>" + esc(variant) + "</b>";
    if (!str(e, "activation").empty()) b += ", activation " + esc(str(e, "activation"));
    if (!str(e, "split").empty()) b += ", " + esc(str(e, "split")) + " split";
    b += ". Energies are normalised by the detector's energy scale (" +
         fmt_g(num(e, "energy_scale", f)) +
         " raw units); the paper does not state its units. <sup>&dagger;</sup>The paper's "
         "headline rates are for 2.5&times;10<sup>6</sup> samples (accuracy 94.1%).</p></div>";
    // Confusion matrix
    b += "<div><h3>Confusion matrix</h3>";
    const auto it = e.find("confusion");
    if (it != e.end() && it->is_array() && it->size() == 2 && (*it)[0].is_array() &&
        (*it)[1].is_array() && (*it)[0].size() == 2 && (*it)[1].size() == 2) {
      double c[2][2];
      double total = 0;
      for (int r = 0; r < 2; ++r)
        for (int k = 0; k < 2; ++k) {
          const json& v = (*it)[size_t(r)][size_t(k)];
          if (!v.is_number()) throw ParseError(f, 0, "\"confusion\" must hold 4 numbers");
          c[r][k] = v.get<double>();
          total += c[r][k];
        }
      const char* names[2][2] = {{"true negative", "false positive"}, {"false negative", "true positive"}};
      b += "<table class=\"confusion\"><tr><td></td><th colspan=\"2\">predicted</th></tr>"
           "<tr><td></td><th>free</th><th>colliding</th></tr>";
      for (int r = 0; r < 2; ++r) {
        b += std::string("<tr><th class=\"rowh\">") + (r ? "actually colliding" : "actually free") + "</th>";
        for (int k = 0; k < 2; ++k) {
          const double share = total > 0 ? c[r][k] / total : 0;
          char style[96];
          std::snprintf(style, sizeof style, "--a:%.3f", std::min(1.0, 0.12 + 1.6 * share));
          b += std::string("<td class=\"cm ") + (r == k ? "good" : "bad") + "\" style=\"" + style +
               "\"><div class=\"cmv\">" + fmt_int(c[r][k]) + "</div><div class=\"cml\">" +
               names[r][k] + " &middot; " + fmt_pct(share) + "</div></td>";
        }
        b += "</tr>";
      }
      b += "</table>";
    } else {
      b += "<p class=\"missing\">No confusion matrix in evaluate.json.</p>";
    }
    b += "</div></div>";
    b += contact_types_block(member(e, "contact_types"), f, regions);
  } else {
    b += missing_note("evaluate.json");
  }
  // tables.json
  if (run.has_tables) {
    const std::string f = run.path("tables.json");
    const json* rows = nullptr;
    if (run.tables.is_object() && run.tables.contains("rows")) rows = &run.tables["rows"];
    if (!rows || !rows->is_array()) throw ParseError(f, 0, "expected {\"rows\": [...]}");
    b += "<h3>Variants and data sets (Tables 1 and 2)</h3><table class=\"data\"><thead><tr>"
         "<th>data set</th><th>variant</th><th>samples</th><th>CLASSIFY</th><th>paper</th>"
         "<th>MSE</th><th>paper</th><th>RANK</th><th>paper</th><th>FP</th><th>FN</th>"
         "<th>training</th></tr></thead><tbody>";
    for (const json& r : *rows) {
      if (!r.is_object()) throw ParseError(f, 0, "every row must be an object");
      const std::string variant = str(r, "variant"), dataset = str(r, "dataset");
      double pm = NAN, prk = NAN, pc = NAN;
      if (r.contains("paper") && r["paper"].is_object()) {
        pm = num(r["paper"], "mse", f);
        prk = num(r["paper"], "rank", f);
        pc = num(r["paper"], "classify", f);
      } else if (const PaperRow* p = paper_row(variant); p && dataset == "scape") {
        pm = p->mse, prk = p->rank, pc = p->classify;
      }
      b += "<tr><td>" + esc(dataset) + "</td><td>" + esc(variant) + "</td><td class=\"num\">" +
           fmt_int(num(r, "samples", f)) + "</td>" + vs(fmt_pct(num(r, "classify", f)), fmt_pct(pc)) +
           vs(fmt_g(num(r, "mse", f)), fmt_g(pm)) + vs(fmt_g(num(r, "rank", f)), fmt_g(prk)) +
           "<td class=\"num\">" + fmt_pct(num(r, "fp_rate", f)) + "</td><td class=\"num\">" +
           fmt_pct(num(r, "fn_rate", f)) + "</td><td class=\"num\">" + fmt_s(num(r, "train_s", f)) +
           "</td></tr>";
    }
    b += "</tbody></table>";
  }
  return section("evaluation", "Learned detector: evaluation (Table 1)", b,
                 "How well the stage-2 networks predict collisions of decoded poses they did not "
                 "train on, against the LCollision paper's SCAPE figures.");
}

std::string response_section(const Run& run, const std::vector<ShownPose>& shown) {
  std::string b;
  if (run.has_summary) {
    const json& s = run.summary;
    const std::string f = run.path("resolve/summary.json");
    b += "<table class=\"data narrow\"><thead><tr><th></th><th>this run</th><th>paper (SCAPE, 3000 poses)</th></tr></thead><tbody>";
    b += "<tr><th>poses resolved</th>" + vs(fmt_int(num(s, "poses", f)), "3000") + "</tr>";
    b += "<tr><th>success (classifier &le; 0.5)</th>" + vs(fmt_pct(num(s, "classifier_success_rate", f)), "85.6%") + "</tr>";
    b += "<tr><th>certified collision-free (exact)</th>" + vs(fmt_pct(num(s, "certified_rate", f)), "not checked") + "</tr>";
    b += "<tr><th>&nbsp;&nbsp;by the learned constraint / by the exact fallback</th>" +
         vs(fmt_pct(num(s, "certified_by_rounds_rate", f)) + " / " + fmt_pct(num(s, "fallback_rate", f)), kDash) + "</tr>";
    b += "<tr><th>solver reached its bound</th>" + vs(fmt_pct(num(s, "solver_success_rate", f)), kDash) + "</tr>";
    b += "<tr><th>energy decrease (mean)</th>" + vs(fmt_pct(num(s, "energy_decrease", f)), "80.9%") + "</tr>";
    b += "<tr><th>iterations (mean / median)</th>" +
         vs(fmt_g(num(s, "mean_iterations", f)) + " / " + fmt_g(num(s, "median_iterations", f)), "2.09") + "</tr>";
    b += "<tr><th>time per pose (mean / median)</th>" +
         vs(fmt_s(num(s, "mean_ms", f) / 1e3) + " / " + fmt_s(num(s, "median_ms", f) / 1e3), "0.25 s") + "</tr>";
    b += "<tr><th>mean vertex drift</th>" + vs(fmt_g(num(s, "drift_mm", f)) + " mm", kDash) + "</tr>";
    // `resolve --sequence`: the response along an animation's frames (response/sequence.h).
    const json& q = member(s, "sequence");
    if (!q.empty()) {
      b += "<tr><th>frames of one animation</th>" + vs(fmt_int(num(q, "frames", f)), kDash) + "</tr>";
      b += "<tr><th>the correction's change per frame (mean / largest)</th>" +
           vs(fmt_g(num(q, "correction_jump_mm", f)) + " / " + fmt_g(num(q, "correction_jump_mm_max", f)) + " mm", kDash) +
           "</tr>";
      b += "<tr><th>acceleration out / in (mean per frame&sup2;)</th>" +
           vs(fmt_g(num(q, "acceleration_out_mm", f)) + " / " + fmt_g(num(q, "acceleration_in_mm", f)) + " mm", kDash) +
           "</tr>";
      const json& m = member(q, "smooth");
      if (!m.empty())
        b += "<tr><th>smoothed over the frames (frames changed; change per frame before)</th>" +
             vs(fmt_int(num(m, "frames_changed", f)) + "; " + fmt_g(num(m, "correction_jump_mm_unsmoothed", f)) + " mm",
                kDash) +
             "</tr>";
    }
    b += "</tbody></table>";
  } else {
    b += missing_note("resolve/summary.json");
  }
  b += "<div class=\"figs\">";
  b += "<figure>" + (run.fig4.empty() ? missing_note("resolve/fig4_iterations_time.svg") : run.fig4) +
       "<figcaption>Figure 4: iterations and time per solve.</figcaption></figure>";
  b += "<figure>" + (run.fig5.empty() ? missing_note("resolve/fig5_energy_change.svg") : run.fig5) +
       "<figcaption>Figure 5: relative change of the penetration energy.</figcaption></figure>";
  if (!run.fig_sequence.empty())
    b += "<figure>" + run.fig_sequence +
         "<figcaption>Along the animation (resolve --sequence): the correction's size per frame and its "
         "change from the frame before.</figcaption></figure>";
  b += "</div>";
  if (run.has_poses) {
    const std::string f = run.path("resolve/poses.json");
    std::set<std::string> in_view;
    for (const ShownPose& p : shown) in_view.insert(p.id);
    b += "<h3>Every resolved pose</h3><div class=\"scroll\"><table class=\"data poses\"><thead><tr>"
         "<th>pose</th><th>certified</th><th>classifier</th><th>pairs in &rarr; out</th>"
         "<th>energy in &rarr; out</th><th>iterations</th><th>rounds</th><th>time</th>"
         "<th>drift</th></tr></thead><tbody>";
    for (const json& p : run.poses) {
      const std::string id = str(p, "id");
      const bool cert = num(p, "certified", f) == 1.0;
      const bool cls = num(p, "classifier_success", f) == 1.0;
      const bool view = in_view.count(id) > 0;
      b += std::string("<tr") + (view ? " class=\"viewable\" data-pose=\"" + esc(id) + "\" title=\"show in the 3D view\"" : "") +
           "><td>" + esc(id) + (view ? " <span class=\"eye\">&#9673;</span>" : "") + "</td><td>" +
           (cert ? "<span class=\"ok\">&#10003; yes</span>" : "<span class=\"no\">&#10007; no</span>") +
           "</td><td>" + (cls ? "free" : "colliding") + "</td><td class=\"num\">" +
           fmt_int(num(p, "pairs_before", f)) + " &rarr; " + fmt_int(num(p, "pairs_after", f)) +
           "</td><td class=\"num\">" + fmt_g(num(p, "energy_before", f)) + " &rarr; " +
           fmt_g(num(p, "energy_after", f)) + "</td><td class=\"num\">" +
           fmt_int(num(p, "iterations", f)) + "</td><td class=\"num\">" + fmt_int(num(p, "rounds", f)) +
           "</td><td class=\"num\">" + fmt_s(num(p, "ms", f) / 1e3) + "</td><td class=\"num\">" +
           fmt_g(num(p, "drift_mm", f)) + " mm</td></tr>";
    }
    b += "</tbody></table></div>";
  }
  return section("response", "Collision response (Figures 4 and 5)", b,
                 "Each colliding start code is moved to the nearest code the classifier calls "
                 "free; the result is then checked by the exact detector (certified) or marked "
                 "failed.");
}

std::string timing_section(const Run& run) {
  std::string b;
  if (run.has_bench) {
    const json& j = run.bench;
    const std::string f = run.path("bench_detect.json");
    const double n = num(j, "samples", f);
    const json ex = j.contains("exact") ? j["exact"] : json::object();
    const json sm = j.contains("speedup_from_meshes") ? j["speedup_from_meshes"] : json::object();
    const json sl = j.contains("speedup_from_latent") ? j["speedup_from_latent"] : json::object();
    const double learned = num(j, "learned_s", f);
    const char* one = std::isfinite(learned) ? "1&times;" : "&mdash;";  // the ratios' base
    b += "<table class=\"data\"><thead><tr><th>method (" + fmt_int(n) +
         " poses)</th><th>time</th><th>poses / s</th><th>learned is faster, from meshes</th>"
         "<th>from latent codes</th></tr></thead><tbody>";
    b += "<tr class=\"hl\"><th>learned detector (batch " + fmt_int(num(j, "batch", f)) + ")</th><td class=\"num\">" +
         fmt_s(learned) + "</td><td class=\"num\">" + fmt_int(num(j, "learned_samples_per_s", f)) +
         "</td><td class=\"num\">" + one + "</td><td class=\"num\">" + one + "</td></tr>";
    const char* rows[3][2] = {{"ours_s", "exact detector (ours)"},
                              {"fcl_paper_s", "FCL as in the paper (OBBRSS)"},
                              {"fcl_self_s", "FCL self-traversal (AABB)"}};
    const char* keys[3] = {"ours", "fcl_paper", "fcl_self"};
    for (int r = 0; r < 3; ++r) {
      const double t = num(ex, rows[r][0], f);
      if (!std::isfinite(t)) continue;
      b += std::string("<tr><th>") + rows[r][1] + "</th><td class=\"num\">" + fmt_s(t) +
           "</td><td class=\"num\">" + fmt_int(n / t) + "</td><td class=\"num\">" +
           fmt_x(num(sm, keys[r], f)) + "</td><td class=\"num\">" + fmt_x(num(sl, keys[r], f)) + "</td></tr>";
    }
    b += "</tbody></table>";
    b += "<p class=\"small\">Decoding the latent codes to meshes (needed by the exact methods when "
         "starting from codes): " + fmt_s(num(j, "decode_s", f)) + ". Learned detector: " +
         fmt_g(num(j, "flops_per_sample", f)) + " FLOP per pose; at the measured SGEMM rate (" +
         fmt_g(num(j, "sgemm_gflops", f)) + " GFLOP/s) it runs at " +
         fmt_pct(num(j, "roofline_share", f)) + " of that bound.";
    const double nf = num(j, "fcl_samples", f);
    if (std::isfinite(nf) && std::isfinite(n) && nf < n)
      b += " FCL was timed on the first " + fmt_int(nf) + " poses and scaled to all.";
    if (j.contains("accuracy") && j["accuracy"].is_object()) {
      const json& a = j["accuracy"];
      b += " On these poses the learned detector agrees with the exact labels on " +
           fmt_pct(num(a, "classify", f)) + " (false positives " + fmt_pct(num(a, "fp_rate", f)) +
           ", false negatives " + fmt_pct(num(a, "fn_rate", f)) + " of all poses).";
    }
    b += "</p>";
  } else {
    b += missing_note("bench_detect.json");
  }
  b += "<p class=\"small\">Paper (Table 3, SCAPE, 1.5&times;10<sup>4</sup> poses, 4-core CPU): FCL 83 s; "
       "learned 3.99 s on the CPU (21&times;), 1.02 s on a GTX 1080 Ti (81&times;).</p>";
  return section("timing", "Detection time against FCL (Table 3)", b);
}

std::string stages_section(const Run& run) {
  if (!run.has_run) return "";
  const auto it = run.run.find("stages");
  if (it == run.run.end() || !it->is_object() || it->empty()) return "";
  double total = 0, mx = 0;
  for (const auto& [k, v] : it->items())
    if (v.is_number()) total += v.get<double>(), mx = std::max(mx, v.get<double>());
  std::string b = "<div class=\"bars\">";
  for (const auto& [k, v] : it->items()) {
    if (!v.is_number()) throw ParseError(run.path("run.json"), 0, "stage \"" + k + "\" is not a number of seconds");
    char w[32];
    std::snprintf(w, sizeof w, "%.1f%%", mx > 0 ? 100 * v.get<double>() / mx : 0);
    b += "<div class=\"bar\"><span class=\"bl\">" + esc(k) + "</span><span class=\"bt\"><span class=\"bf\" style=\"width:" +
         w + "\"></span></span><span class=\"bv\">" + fmt_s(v.get<double>()) + "</span></div>";
  }
  b += "<div class=\"bar total\"><span class=\"bl\">total</span><span class=\"bt\"></span><span class=\"bv\">" +
       fmt_s(total) + "</span></div></div>";
  return section("stages", "Pipeline stages", b);
}

// ---- active learning -------------------------------------------------------------------------

const char* kSeriesColours[] = {"#2f6fd0", "#d07a1f", "#3a9a4a", "#9a3ab0", "#b03030", "#208a8a"};

// The rounds of an active run; a ParseError unless it is an `lcollision active` state file.
const json& active_rounds(const ActiveRun& a) {
  if (!a.state.is_object() || str(a.state, "format") != "lcollision-active-1")
    throw ParseError(a.file, 0, "not an `lcollision active` state file (format \"lcollision-active-1\")");
  const auto it = a.state.find("rounds");
  if (it == a.state.end() || !it->is_array()) throw ParseError(a.file, 0, "expected \"rounds\": [...]");
  for (const json& r : *it)
    if (!r.is_object()) throw ParseError(a.file, 0, "every round must be an object");
  return *it;
}


bool any_finite(const std::vector<double>& v) {
  return std::any_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

std::string active_section(const Run& run) {
  if (run.active.empty() && run.uniform.empty()) return "";
  LinePlotOptions acc, share;
  acc.title = "Test accuracy against exact labels";
  acc.xlabel = "exact labels used";
  acc.ylabel = "CLASSIFY on the test set";
  acc.y_percent = true;
  acc.references = {{0.97, "97%"}};
  share.title = "Poses the cascade sends to the exact detector (97%, fn \u2264 2%)";
  share.xlabel = acc.xlabel;
  share.ylabel = "share of the test set";
  share.y_percent = true;
  share.ylo = 0;
  std::vector<LineSeries> acc_s, share_s;
  double xmin = INFINITY, xmax = 0;
  const auto seen = [&](double x) {
    if (std::isfinite(x) && x > 0) xmin = std::min(xmin, x), xmax = std::max(xmax, x);
  };
  std::string tables;
  bool any_test = false;
  for (size_t k = 0; k < run.active.size(); ++k) {
    const ActiveRun& a = run.active[k];
    const json& rounds = active_rounds(a);
    const std::string colour = kSeriesColours[k % 6];
    LineSeries net{a.name + ": network", colour, {}, {}, false, true};
    LineSeries cas{a.name + ": cascade, calibrated band", colour, {}, {}, true, true};
    LineSeries fitted{a.name + ": band fitted on the test set", colour, {}, {}, true, true};
    LineSeries applied{a.name + ": calibrated band", colour, {}, {}, false, true};
    std::string rows;
    double total = NAN;
    for (const json& r : rounds) {
      const double x = num(r, "labels_used", a.file);
      seen(x);
      const json& t = member(r, "test");
      const json& ap = member(t, "defer_applied");
      const json& cal = member(r, "calibration");
      net.x.push_back(x), net.y.push_back(num(t, "classify", a.file));
      cas.x.push_back(x), cas.y.push_back(num(ap, "classify", a.file));
      fitted.x.push_back(x), fitted.y.push_back(num(t, "defer_share", a.file));
      applied.x.push_back(x), applied.y.push_back(num(ap, "share", a.file));
      if (std::isfinite(num(t, "classify", a.file))) any_test = true;
      total = num(r, "total_seconds", a.file);
      rows += "<tr><td class=\"num\">" + fmt_int(num(r, "round", a.file)) + "</td><td class=\"num\">" +
              fmt_int(num(r, "labels", a.file)) + "</td><td class=\"num\">" + fmt_int(x) + "</td><td class=\"num\">" +
              fmt_pct(num(r, "colliding_share", a.file)) + "</td><td class=\"num\">" +
              fmt_pct(num(r, "validation_classify", a.file)) + "</td><td class=\"num ours\">" +
              fmt_pct(num(t, "classify", a.file), 2) + "</td><td class=\"num\">" + fmt_pct(num(t, "fp_rate", a.file)) +
              "</td><td class=\"num\">" + fmt_pct(num(t, "fn_rate", a.file)) + "</td><td class=\"num\">" +
              fmt_g(num(t, "auc", a.file), 3) + "</td><td class=\"num\">" +
              (std::isfinite(num(cal, "defer_lo", a.file))
                   ? "[" + fmt_g(num(cal, "defer_lo", a.file), 4) + ", " + fmt_g(num(cal, "defer_hi", a.file), 4) + ")"
                   : std::string(kDash)) +
              "</td><td class=\"num\">" + fmt_pct(num(ap, "share", a.file)) + "</td><td class=\"num ours\">" +
              fmt_pct(num(ap, "classify", a.file), 2) + "</td><td class=\"num\">" + fmt_pct(num(ap, "fn_rate", a.file)) +
              "</td><td class=\"num\">" + fmt_s(num(r, "seconds", a.file)) + "</td></tr>";
    }
    acc_s.push_back(net);
    if (any_finite(cas.y)) acc_s.push_back(cas);
    if (any_finite(applied.y)) share_s.push_back(applied);
    if (any_finite(fitted.y)) share_s.push_back(fitted);
    const json& args = member(a.state, "arguments");
    tables += "<h3>" + esc(a.name) + "</h3><p class=\"small\">Budget " + fmt_int(num(a.state, "budget", a.file)) +
              " exact labels (" + fmt_int(num(a.state, "labels_used", a.file)) + " used" +
              (std::isfinite(num(args, "calibration", a.file)) && num(args, "calibration", a.file) > 0
                   ? ", " + fmt_int(num(args, "calibration", a.file)) + " of them a held-out calibration set"
                   : std::string()) +
              "), strategy <b>" + esc(str(args, "strategy")) + "</b>, " + fmt_int(num(args, "candidates", a.file)) +
              " candidates per round, seed " + esc(str(args, "seed")) + "; " +
              (num(a.state, "complete", a.file) == 1.0 ? "complete" : "<b>not complete</b>") + ", " +
              fmt_s(total) + " in all. File <code>" + esc(a.file) + "</code>.</p>";
    tables += "<div class=\"scroll\"><table class=\"data\"><thead><tr><th>round</th><th>new labels</th>"
              "<th>labels used</th><th>colliding (chosen)</th><th>validation</th><th>test CLASSIFY</th>"
              "<th>fp</th><th>fn</th><th>AUC</th><th>calibrated band</th><th>sent to exact</th>"
              "<th>cascade CLASSIFY</th><th>cascade fn</th><th>round time</th></tr></thead><tbody>" +
              rows + "</tbody></table></div>";
  }
  if (!run.uniform.empty()) {
    std::vector<const UniformBaseline*> u;
    for (const UniformBaseline& b : run.uniform) u.push_back(&b);
    std::stable_sort(u.begin(), u.end(), [](auto* a, auto* b) { return a->labels < b->labels; });
    LineSeries net{"uniform: network", "#777777", {}, {}, false, true};
    LineSeries cas{"uniform: cascade", "#777777", {}, {}, true, true};
    LineSeries sh{"uniform: its cascade band", "#777777", {}, {}, false, true};
    std::string rows;
    for (const UniformBaseline* b : u) {
      seen(b->labels);
      // The band applied to the test set when evaluate had one, else its test-fitted band.
      const json& ap = member(b->eval, "defer_applied").empty() ? member(b->eval, "defer") : member(b->eval, "defer_applied");
      net.x.push_back(b->labels), net.y.push_back(num(b->eval, "classify", b->file));
      cas.x.push_back(b->labels), cas.y.push_back(num(ap, "classify", b->file));
      sh.x.push_back(b->labels), sh.y.push_back(num(ap, "share", b->file));
      rows += "<tr><td class=\"num\">" + fmt_int(b->labels) + "</td><td class=\"num ours\">" +
              fmt_pct(num(b->eval, "classify", b->file), 2) + "</td><td class=\"num\">" +
              fmt_pct(num(b->eval, "fp_rate", b->file)) + "</td><td class=\"num\">" +
              fmt_pct(num(b->eval, "fn_rate", b->file)) + "</td><td class=\"num\">" +
              fmt_g(num(b->eval, "auc", b->file), 3) + "</td><td class=\"num\">" + fmt_int(num(b->eval, "samples", b->file)) +
              "</td><td class=\"num\">" + fmt_pct(num(ap, "share", b->file)) + "</td><td class=\"num\">" +
              fmt_pct(num(ap, "classify", b->file), 2) + "</td><td><code>" + esc(b->file) + "</code></td></tr>";
    }
    acc_s.push_back(net);
    if (any_finite(cas.y)) acc_s.push_back(cas);
    if (any_finite(sh.y)) share_s.push_back(sh);
    tables += "<h3>Uniform baselines</h3><table class=\"data\"><thead><tr><th>exact labels</th><th>test CLASSIFY</th>"
              "<th>fp</th><th>fn</th><th>AUC</th><th>test samples</th><th>sent to exact</th><th>cascade CLASSIFY</th>"
              "<th>evaluate file</th></tr></thead><tbody>" + rows + "</tbody></table>";
    any_test = any_test || any_finite(net.y);
  }
  // The paper's uniform figures (SCAPE), where they fall inside the plotted label range.
  {
    LineSeries paper{"paper (SCAPE, uniform)", "#b0b0b0", {}, {}, false, false};
    for (const auto& [x, y] : {std::pair{5e4, 0.828}, std::pair{2.5e6, 0.941}})
      if (x >= xmin / 2 && x <= xmax * 2) paper.x.push_back(x), paper.y.push_back(y);
    if (!paper.x.empty()) acc_s.push_back(paper);
  }
  acc.log_x = share.log_x = xmax > 8 * xmin;
  std::string b;
  if (any_test) {
    b += "<div class=\"figs\"><figure>" + line_plot_svg(acc_s, acc) +
         "<figcaption>Network alone (solid) and the cascade (dashed): the network with the exact "
         "detector on the codes whose probability falls in the band chosen on held-out calibration "
         "codes.</figcaption></figure>";
    if (!share_s.empty())
      b += "<figure>" + line_plot_svg(share_s, share) +
           "<figcaption>The cascade's exact share: its band chosen on the calibration codes and "
           "applied unchanged (solid), and the band the test set itself would choose "
           "(dashed).</figcaption></figure>";
    b += "</div>";
  } else {
    b += "<p class=\"missing\">The active runs were not scored on an independent test set "
         "(<code>lcollision active --test FILE</code>); the table shows the validation split of the "
         "chosen samples, which over-represents the hard cases.</p>";
  }
  b += tables;
  return section("active", "Active learning (beyond the paper)", b,
                 "Each round labels the candidate codes the detector is least sure of, retrains, "
                 "and is scored on an independent uniform test set; uniform baselines are "
                 "detectors trained on as many uniformly drawn labels, scored on the same set.");
}

std::string summary_value(const json& v) {
  if (v.is_number_integer() || v.is_number_unsigned()) return fmt_int(v.get<double>());
  if (v.is_number()) {
    const double x = v.get<double>();
    return fmt_g(x, 4);
  }
  if (v.is_boolean()) return v.get<bool>() ? "yes" : "no";
  if (v.is_string()) return esc(v.get<std::string>());
  return esc(v.dump(-1, ' ', false, json::error_handler_t::replace));
}

std::string key_label(std::string k) {
  std::replace(k.begin(), k.end(), '_', ' ');
  return esc(k);
}

// The cards of run.json's "summary" (`lcollision demo`'s key figures): the keys the demo
// writes get a label and a unit; those the headline cards already show (from evaluate.json,
// resolve/summary.json, bench_detect.json, when present) are left out; any other scalar key
// is shown as it is, after them.
std::string run_summary_cards(const json& summary, bool has_eval, bool has_resolve, bool fcl_card_shown) {
  enum Unit { kShare, kMm, kMs, kUs, kTimes };
  enum Shown { kNowhere, kEval, kResolve, kBench };
  struct Known { const char* key; const char* label; Unit unit; Shown shown; };
  static const Known known[] = {
      {"classify", "collision classification accuracy", kShare, kEval},
      {"fp_rate", "false positives", kShare, kEval},
      {"fn_rate", "false negatives", kShare, kEval},
      {"collision_share", "colliding samples (evaluation)", kShare, kNowhere},
      {"certified_rate", "responses certified collision-free", kShare, kResolve},
      {"certified_by_rounds_rate", "responses certified by the learned rounds", kShare, kNowhere},
      {"fallback_rate", "responses certified by the exact fallback", kShare, kNowhere},
      {"classifier_success", "response success (classifier)", kShare, kResolve},
      {"drift_mm", "mean vertex drift of a response", kMm, kNowhere},
      {"median_ms", "median time per response", kMs, kNowhere},
      {"learned_us_per_sample", "learned detection per pose", kUs, kNowhere},
      {"speedup_vs_fcl_paper", "learned detection vs FCL", kTimes, kBench},
      {"speedup_vs_exact", "learned detection vs the exact detector", kTimes, kNowhere},
  };
  std::string cards;
  const auto known_number = [&](const std::string& k) {
    for (const Known& c : known)
      if (k == c.key) return summary.at(k).is_number();
    return false;
  };
  for (const Known& f : known) {  // in the table's order
    const auto it = summary.find(f.key);
    if (it == summary.end() || !it->is_number()) continue;
    if ((f.shown == kEval && has_eval) || (f.shown == kResolve && has_resolve) ||
        (f.shown == kBench && fcl_card_shown))
      continue;
    const double x = it->get<double>();
    std::string value;
    switch (f.unit) {
      case kShare: value = fmt_pct(x); break;
      case kMm: value = fmt_g(x, 4) + " mm"; break;
      case kMs: value = fmt_g(x, 4) + " ms"; break;
      case kUs: value = fmt_g(x, 4) + " &micro;s"; break;
      case kTimes: value = fmt_x(x); break;
    }
    cards += card(value, f.label);
  }
  for (const auto& [k, v] : summary.items())  // then the others, as they are
    if (!v.is_object() && !v.is_array() && !known_number(k)) cards += card(summary_value(v), key_label(k));
  return cards;
}

// The colour of domain k in `lcollision domains` (apps/cmd_embedding.cpp: golden_hue,
// 0.15 + 0.85 rgb).
std::string domain_colour(int k) {
  const std::array<float, 3> c = golden_hue(k);
  char b[16];
  std::snprintf(b, sizeof b, "#%02x%02x%02x", int(std::lround(255 * (0.15f + 0.85f * c[0]))),
                int(std::lround(255 * (0.15f + 0.85f * c[1]))), int(std::lround(255 * (0.15f + 0.85f * c[2]))));
  return b;
}

// The colour of contact region k: golden-angle hues at three lightness levels, so that
// neighbouring indices differ in hue and every third index also in lightness.
std::array<unsigned char, 3> region_rgb(int k) {
  const std::array<float, 3> c = golden_hue(k);
  static constexpr float kLo[3] = {0.25f, 0.05f, 0.45f}, kSpan[3] = {0.75f, 0.6f, 0.55f};
  const int l = k % 3;
  std::array<unsigned char, 3> rgb;
  for (int i = 0; i < 3; ++i) rgb[size_t(i)] = (unsigned char)std::lround(255 * (kLo[l] + kSpan[l] * c[size_t(i)]));
  return rgb;
}

// The contact regions' view (when the run has a viewer) and legend: region k's colour, its
// number as in the heat maps, and its vertex count.
std::string region_block(const std::vector<int>& vertex_region, int R, bool viewer, const std::string& no_viewer) {
  std::vector<int> size(size_t(R), 0);
  for (int r : vertex_region) ++size[size_t(r)];
  std::string b = "<h3 id=\"contact-regions\">The regions</h3>";
  b += viewer ? "<div class=\"view\" id=\"region-view\"><div class=\"hint\">drag to rotate</div></div>" : no_viewer;
  constexpr int kLegend = 128;  // more swatches than this say little
  if (R <= kLegend) {
    b += "<div class=\"legend\">";
    for (int k = 0; k < R; ++k) {
      const auto c = region_rgb(k);
      char col[8];
      std::snprintf(col, sizeof col, "#%02x%02x%02x", c[0], c[1], c[2]);
      b += "<span class=\"lg\"><i style=\"background:" + std::string(col) + "\"></i>" + std::to_string(k) +
           " <small>" + fmt_int(size[size_t(k)]) + " v</small></span>";
    }
    b += "</div>";
  }
  b += "<p class=\"small\">The reference of the model (front and back) coloured by contact region, the "
       "numbers of the heat maps above (each vertex in the region of its geodesically nearest seed; a "
       "triangle counts in its first vertex's region).</p>";
  return b;
}

// Legend of the domains (vertices whose strongest domain is k) and the stage-1
// reconstruction errors, from model.json's "report" (train-embedding).
std::string stage1_block(const json& model, const std::string& f) {
  const json rep = model.contains("report") && model["report"].is_object() ? model["report"] : json::object();
  std::string b;
  const auto sizes = rep.find("domain_sizes");
  if (sizes != rep.end() && sizes->is_array() && !sizes->empty()) {
    b += "<h3>Domains</h3><div class=\"legend\">";
    for (size_t k = 0; k < sizes->size(); ++k) {
      const json& v = (*sizes)[k];
      if (!v.is_number()) throw ParseError(f, 0, "\"domain_sizes\" must hold numbers");
      b += "<span class=\"lg\"><i style=\"background:" + domain_colour(int(k)) + "\"></i>" +
           std::to_string(k + 1) + " <small>" + fmt_int(v.get<double>()) + " v</small></span>";
    }
    b += "</div><p class=\"small\">Pure domain colours and the vertices whose strongest domain each is; "
         "the mesh mixes them by weight (mean strongest weight " +
         fmt_pct(num(rep, "mean_max_attention", f)) + ").</p>";
  }
  const auto row = [&](const char* key, const char* label) {
    if (!rep.contains(key) || !rep[key].is_object()) return std::string();
    const json& e = rep[key];
    return std::string("<tr><th>") + label + " (" + fmt_int(num(e, "poses", f)) + " poses)</th><td class=\"num\">" +
           fmt_g(num(e, "level1_mm", f)) + "</td><td class=\"num ours\">" + fmt_g(num(e, "bilevel_mm", f)) +
           "</td><td class=\"num\">" + fmt_g(num(e, "pca_mm", f)) + "</td></tr>";
  };
  const std::string rows = row("train", "training") + row("heldout", "held out");
  if (!rows.empty())
    b += "<h3>Stage-1 reconstruction</h3><table class=\"data narrow\"><thead><tr><th>RMS vertex error (mm)</th>"
         "<th>level 1 (" + fmt_int(num(model, "z0", f)) + " dims)</th><th>bilevel (" +
         fmt_int(num(model, "latent_dim", f)) + " dims)</th><th>PCA (" + fmt_int(num(rep, "pca_dims", f)) +
         " dims)</th></tr></thead><tbody>" + rows + "</tbody></table>";
  return b;
}

}  // namespace

std::string bundled_three_dir() {
  std::vector<fs::path> candidates;
  // $LCOL_THREE_DIR is the user's choice: taken as it is, so that a report made without the
  // files there says where it looked (as $LCOL_ASSETS is for the body), not a copy elsewhere.
  if (const char* env = std::getenv("LCOL_THREE_DIR"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path() / "third_party" / "three" / "node_modules" / "three");
  if (const std::string share = installed_share_dir(); !share.empty()) candidates.push_back(fs::path(share) / "three");
#ifdef LCOL_THREE_DIR
  candidates.push_back(LCOL_THREE_DIR);
#endif
  for (const fs::path& c : candidates)
    if (fs::is_regular_file(c / "build" / "three.min.js", ec)) return c.string();
  return "";
}

ReportSummary write_report(const ReportOptions& o) {
  Run run;
  run.dir = o.run;
  {
    std::error_code ec;
    if (!fs::is_directory(o.run, ec)) throw IoError(o.run, "no such run folder");
  }
  const std::string out = o.out.empty() ? (fs::path(o.run) / "report").string() : o.out;
  if (o.max_poses < 0) throw InvalidArgument("--poses must be >= 0");

  run.has_run = run.load("run.json", run.run);
  if (run.has_run) expect_object(run.run, run.path("run.json"));
  run.has_eval = run.load("evaluate.json", run.evaluate);
  if (run.has_eval) expect_object(run.evaluate, run.path("evaluate.json"));
  run.has_tables = run.load("tables.json", run.tables);
  run.has_bench = run.load("bench_detect.json", run.bench);
  if (run.has_bench) expect_object(run.bench, run.path("bench_detect.json"));
  run.has_summary = run.load("resolve/summary.json", run.summary);
  if (run.has_summary) expect_object(run.summary, run.path("resolve/summary.json"));
  run.has_poses = run.load("resolve/poses.json", run.poses);
  if (run.has_poses && !run.poses.is_array())
    throw ParseError(run.path("resolve/poses.json"), 0, "expected a JSON array of poses");
  for (const char* svg : {"resolve/fig4_iterations_time.svg", "resolve/fig5_energy_change.svg"}) {
    std::string& into = std::strcmp(svg, "resolve/fig4_iterations_time.svg") == 0 ? run.fig4 : run.fig5;
    if (run.exists(svg)) {
      into = inline_svg(run.path(svg));
      run.found.push_back(svg);
    } else {
      run.missing.push_back(svg);
    }
  }

  if (run.exists("resolve/fig_sequence.svg")) {  // only a --sequence run has it: never missing
    run.fig_sequence = inline_svg(run.path("resolve/fig_sequence.svg"));
    run.found.push_back("resolve/fig_sequence.svg");
  }

  // Active-learning state files: the options' and RUN/*.active.json (each once).
  {
    std::vector<std::string> files = o.active;
    std::error_code ec;
    std::vector<std::string> in_run;
    for (const auto& e : fs::directory_iterator(o.run, ec)) {
      const std::string n = e.path().filename().string();
      if (e.is_regular_file(ec) && n.size() > 12 && n.compare(n.size() - 12, 12, ".active.json") == 0)
        in_run.push_back(e.path().string());
    }
    std::sort(in_run.begin(), in_run.end());
    files.insert(files.end(), in_run.begin(), in_run.end());
    std::set<std::string> done;
    for (const std::string& f : files) {
      std::error_code ec2;
      const fs::path canon = fs::weakly_canonical(f, ec2);
      if (!done.insert(ec2 ? f : canon.string()).second) continue;
      std::string name = fs::path(f).filename().string();
      name = name.substr(0, name.size() > 12 ? name.size() - 12 : name.size());
      ActiveRun a{f, name, load_json(f)};
      active_rounds(a);  // validates
      run.active.push_back(std::move(a));
      run.found.push_back(f);
    }
    for (const std::string& spec : o.uniform) {
      const size_t colon = spec.find(':');
      double labels = NAN;
      if (colon != std::string::npos && colon > 0) {
        try {
          size_t used = 0;
          labels = std::stod(spec.substr(0, colon), &used);
          if (used != colon) labels = NAN;
        } catch (const std::exception&) {
          labels = NAN;
        }
      }
      if (!(labels >= 1) || !std::isfinite(labels) || colon + 1 >= spec.size())
        throw InvalidArgument("--uniform: expected LABELS:FILE (e.g. 50000:eval_uniform.json), got \"" + spec + "\"");
      UniformBaseline u{labels, spec.substr(colon + 1), json()};
      u.eval = load_json(u.file);
      expect_object(u.eval, u.file);
      run.uniform.push_back(std::move(u));
      run.found.push_back(spec.substr(colon + 1));
    }
  }

  ReportSummary res;
  // A resolve run writing resolve/ now (or killed there): say so, rather than only "missing".
  if (run.exists("resolve/poses.pending.json"))
    res.warnings.push_back("resolve/ is being written by a resolve run, or one was killed there "
                           "(resolve/poses.pending.json): its section is left out or from the earlier "
                           "run; rerun report when that run has finished");
  // ---- meshes: resolved poses and the domains ----
  std::vector<Topology> topos;
  std::vector<ShownPose> shown;
  json poses_js = json::array();
  {
    std::vector<std::pair<std::string, json>> candidates;  // id, stats
    if (run.has_poses) {
      for (const json& p : run.poses) {
        if (!p.is_object()) throw ParseError(run.path("resolve/poses.json"), 0, "every pose must be an object");
        const std::string id = str(p, "id");
        // An id is a file stem in resolve/: one that names another folder is skipped.
        if (id.find('/') != std::string::npos || id == "." || id == "..") continue;
        candidates.push_back({id, p});
      }
    } else {
      std::error_code ec;
      std::vector<std::string> ids;
      if (fs::is_directory(run.path("resolve"), ec))
        for (const auto& e : fs::directory_iterator(run.path("resolve"), ec)) {
          const std::string n = e.path().filename().string();
          if (n.size() > 7 && n.compare(n.size() - 7, 7, "_in.obj") == 0) ids.push_back(n.substr(0, n.size() - 7));
        }
      std::sort(ids.begin(), ids.end());
      for (const std::string& id : ids) candidates.push_back({id, json::object()});
    }
    // The poses that collided before first (in their order): an animation's free frames,
    // answered as they are, have nothing to show.
    std::stable_partition(candidates.begin(), candidates.end(), [](const std::pair<std::string, json>& c) {
      const json& p = c.second;
      return p.is_object() && p.contains("pairs_before") && p["pairs_before"].is_number() &&
             p["pairs_before"].get<double>() > 0;
    });
    int missing_meshes = 0;
    for (const auto& [id, stats] : candidates) {
      if (int(shown.size()) >= o.max_poses) break;
      const std::string in = "resolve/" + id + "_in.obj", outp = "resolve/" + id + "_out.obj";
      if (id.empty() || !run.exists(in) || !run.exists(outp)) {
        ++missing_meshes;
        continue;
      }
      const TriMesh a = read_obj(run.path(in));
      const TriMesh b = read_obj(run.path(outp));
      if (a.F.rows() != b.F.rows() || a.F != b.F || a.V.rows() != b.V.rows())
        throw TopologyError(run.path(outp) + ": not the topology of " + run.path(in));
      const int t = topology_of(topos, a.F, a.V);
      json before = mesh_json(topos[size_t(t)], a.V), after = mesh_json(topos[size_t(t)], b.V);
      const bool certified = stats.is_object() && stats.contains("certified") && stats["certified"].is_boolean() &&
                             stats["certified"].get<bool>();
      if (certified && after["pairs"].get<size_t>() > 0)
        res.warnings.push_back("pose " + id + " is marked certified but the exact detector finds " +
                               std::to_string(after["pairs"].get<size_t>()) + " colliding pairs in " + outp);
      ShownPose sp{id, stats, int(before["pairs"].get<size_t>()), int(after["pairs"].get<size_t>())};
      json pj = {{"id", id}, {"topology", t}, {"before", before}, {"after", after},
                 {"certified", certified}};
      if (stats.is_object()) {
        for (const char* k : {"iterations", "ms", "drift_mm", "energy_before", "energy_after", "rounds"})
          if (stats.contains(k) && stats[k].is_number()) pj[k] = stats[k];
        if (stats.contains("certified") && stats["certified"].is_boolean()) pj["certified_known"] = true;
      }
      poses_js.push_back(pj);
      shown.push_back(sp);
      run.found.push_back(in);
      run.found.push_back(outp);
    }
    // The pose shown first: the certified one with the most colliding pairs before.
    size_t best = 0;
    for (size_t i = 0; i < shown.size(); ++i)
      if (shown[i].pairs_after == 0 && poses_js[i]["certified"].get<bool>() &&
          (!(shown[best].pairs_after == 0 && poses_js[best]["certified"].get<bool>()) ||
           shown[i].pairs_before > shown[best].pairs_before))
        best = i;
    if (best > 0) {
      std::rotate(shown.begin(), shown.begin() + std::ptrdiff_t(best), shown.begin() + std::ptrdiff_t(best) + 1);
      json reordered = json::array({poses_js[best]});
      for (size_t i = 0; i < poses_js.size(); ++i)
        if (i != best) reordered.push_back(poses_js[i]);
      poses_js = reordered;
    }
    if (candidates.empty()) run.missing.push_back("resolve/<id>_in.obj, resolve/<id>_out.obj");
    else if (missing_meshes && shown.empty()) run.missing.push_back("resolve/<id>_in.obj / _out.obj of the listed poses");
  }
  json domains_js = nullptr;
  if (run.exists("domains.ply")) {
    const ColouredMesh m = read_ply_coloured(run.path("domains.ply"));
    run.found.push_back("domains.ply");
    const int t = topology_of(topos, m.F, m.V);
    std::vector<unsigned char> rgb;
    for (const auto& c : m.colours) rgb.insert(rgb.end(), c.begin(), c.end());
    domains_js = {{"topology", t}, {"v", positions_b64(m.V)}, {"c", base64(rgb.data(), rgb.size())},
                  {"coloured", !m.colours.empty()}};
    res.domain_vertices = int(m.V.rows());
    if (m.colours.empty()) res.warnings.push_back("domains.ply has no vertex colours");
  } else {
    run.missing.push_back("domains.ply");
  }
  // ---- the contact head's regions (evaluate.json "contact_types"), on the model's reference ----
  json regions_js = nullptr;
  std::vector<int> vertex_region;
  int region_count = 0;
  std::string region_note;
  if (run.has_eval) {
    const json& ct = member(run.evaluate, "contact_types");
    const auto r = ct.find("regions");
    if (r != ct.end() && r->is_number() && r->get<double>() >= 1 && r->get<double>() <= 4096 &&
        r->get<double>() == std::floor(r->get<double>()))
      region_count = int(r->get<double>());  // otherwise contact_types_block reports the error
  }
  if (region_count > 0) {
    if (!run.exists("model/reference.obj")) {
      region_note = missing_note("model/reference.obj (the mesh the contact regions are drawn on)");
    } else {
      const TriMesh ref = read_obj(run.path("model/reference.obj"));
      if (region_count > ref.V.rows()) {
        res.warnings.push_back("evaluate.json names " + std::to_string(region_count) + " contact regions, more than the " +
                               std::to_string(ref.V.rows()) + " vertices of model/reference.obj");
      } else {
        const ContactRegions cr(ref.V, ref.F, region_count);
        vertex_region = cr.vertex_region();
        std::vector<unsigned char> rgb;
        rgb.reserve(vertex_region.size() * 3);
        for (int k : vertex_region) {
          const auto c = region_rgb(k);
          rgb.insert(rgb.end(), c.begin(), c.end());
        }
        regions_js = {{"topology", topology_of(topos, ref.F, ref.V)}, {"v", positions_b64(ref.V)},
                      {"c", base64(rgb.data(), rgb.size())}, {"coloured", true}, {"regions", region_count}};
      }
    }
  }
  json model;
  const bool has_model = run.load("model/model.json", model);
  if (has_model) expect_object(model, run.path("model/model.json"));
  (run.exists("model/reference.obj") ? run.found : run.missing).push_back("model/reference.obj");
  json topo_js = json::array();
  for (const Topology& t : topos)
    topo_js.push_back({{"faces", faces_b64(t.F)}, {"nf", t.F.rows()}, {"nv", t.reference.rows()}});

  // ---- three.js ----
  {
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec || !fs::is_directory(out))
      throw IoError(out, "cannot create the report folder" +
                             (fs::exists(out) ? std::string(": a file of that name exists") : ": " + ec.message()));
  }
  const fs::path three = o.three_dir;
  const fs::path three_min = three / "build" / "three.min.js";
  const fs::path orbit = three / "examples" / "js" / "controls" / "OrbitControls.js";
  {
    std::error_code ec;
    if (o.three_dir.empty()) {
      res.viewer_note =
          "three.js was not installed when lcollision was built (npm or the registry was "
          "unavailable; rebuild with network access, or pass --three DIR)";
    } else if (!fs::is_regular_file(three_min, ec) || !fs::is_regular_file(orbit, ec)) {
      const bool no_min = !fs::is_regular_file(three_min, ec), no_orbit = !fs::is_regular_file(orbit, ec);
      res.viewer_note = "three.js is not at " + three.string() + " (no " +
                        (no_min ? std::string("build/three.min.js") : std::string()) + (no_min && no_orbit ? " and no " : "") +
                        (no_orbit ? std::string("examples/js/controls/OrbitControls.js") : std::string()) + " there)";
    } else {
      write_text_atomic((fs::path(out) / "three.min.js").string(), read_file(three_min.string()));
      write_text_atomic((fs::path(out) / "OrbitControls.js").string(), read_file(orbit.string()));
      if (fs::is_regular_file(three / "LICENSE", ec))
        write_text_atomic((fs::path(out) / "THREE_LICENSE").string(), read_file((three / "LICENSE").string()));
      res.viewer = true;
    }
  }

  // ---- data.js ----
  const std::string name = run.has_run && !str(run.run, "name").empty() ? str(run.run, "name")
                                                                        : fs::path(o.run).filename().string();
  json data = {{"name", name}, {"topologies", topo_js}, {"poses", poses_js}, {"domains", domains_js},
               {"regions", regions_js}, {"viewer", res.viewer}, {"viewer_note", res.viewer_note}};
  // "</" cannot end a script here: the file is loaded by src, but keep it safe anyway.
  // Names that are not UTF-8 (folders, ids from file names) get U+FFFD instead of failing.
  // data.js and index.html are each written atomically, but not together: data.js carries
  // the hash of its data, index.html the hash it was built with, and the page refuses a
  // data.js of another build (a report run that failed between the two writes, or a
  // data.js copied from another report) instead of showing its numbers.
  const std::string data_text = data.dump(-1, ' ', false, json::error_handler_t::replace);
  Fnv1a64 data_hash;
  data_hash.add(data_text.data(), data_text.size());
  const std::string data_id = data_hash.hex();
  write_text_atomic((fs::path(out) / "data.js").string(),
                    "window.LCOL_DATA = " + data_text + ";\nwindow.LCOL_DATA_ID = \"" + data_id + "\";\n");

  // ---- index.html ----
  const std::string rf = run.path("run.json");
  std::string h;
  h += "<!DOCTYPE html>\n<html lang=\"en\" data-lcol-status=\"loading\" data-lcol-data=\"" + data_id + "\"><head><meta charset=\"utf-8\">"
       "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
       "<title>" + esc(name) + " &middot; lcollision report</title><style>" + std::string(kReportCss) +
       "</style>\n<script>" + std::string(kReportErrorHook) + "</script>\n</head><body>\n";
  h += "<div id=\"errors\" hidden></div>";
  h += "<header><div class=\"wrap\"><div class=\"brand\">lcollision report</div><h1>" + esc(name) + "</h1><p class=\"meta\">";
  std::vector<std::string> meta;
  if (run.has_run) {
    if (!str(run.run, "mesh").empty()) meta.push_back("mesh <b>" + esc(str(run.run, "mesh")) + "</b>");
    if (std::isfinite(num(run.run, "vertices", rf))) meta.push_back(fmt_int(num(run.run, "vertices", rf)) + " vertices");
    if (std::isfinite(num(run.run, "faces", rf))) meta.push_back(fmt_int(num(run.run, "faces", rf)) + " triangles");
    if (std::isfinite(num(run.run, "z0", rf))) meta.push_back("|Z<sub>0</sub>| = " + fmt_int(num(run.run, "z0", rf)) + " domains");
  } else if (!topos.empty()) {
    meta.push_back(fmt_int(double(topos[0].reference.rows())) + " vertices");
    meta.push_back(fmt_int(double(topos[0].F.rows())) + " triangles");
  }
  {
    const std::time_t now = std::time(nullptr);
    char tb[64];
    std::strftime(tb, sizeof tb, "%Y-%m-%d %H:%M", std::localtime(&now));
    meta.push_back(std::string("generated ") + tb);
  }
  for (size_t i = 0; i < meta.size(); ++i) h += (i ? " &middot; " : "") + meta[i];
  h += "</p><nav><a href=\"#viewer\">poses</a><a href=\"#domains\">domains</a><a href=\"#evaluation\">evaluation</a>"
       "<a href=\"#response\">response</a><a href=\"#timing\">timing</a>" +
       std::string(run.active.empty() && run.uniform.empty() ? "" : "<a href=\"#active\">active learning</a>") +
       "<a href=\"#files\">files</a></nav></div></header>\n<main class=\"wrap\">\n";

  // Key figures
  {
    std::string cards;
    bool fcl_card = false;  // the bench's learned-vs-FCL card is shown
    if (run.has_eval) {
      const std::string f = run.path("evaluate.json");
      cards += card(fmt_pct(num(run.evaluate, "classify", f)), "collision classification accuracy", "paper: 82.8%");
      cards += card(fmt_pct(num(run.evaluate, "fp_rate", f)) + " / " + fmt_pct(num(run.evaluate, "fn_rate", f)),
                    "false positives / negatives");
    }
    if (run.has_summary) {
      const std::string f = run.path("resolve/summary.json");
      cards += card(fmt_pct(num(run.summary, "certified_rate", f)), "responses certified collision-free", "exact detector");
      cards += card(fmt_pct(num(run.summary, "classifier_success_rate", f)), "response success (classifier)", "paper: 85.6%");
      cards += card(fmt_pct(num(run.summary, "energy_decrease", f)), "penetration energy decrease", "paper: 80.9%");
    }
    if (run.has_bench) {
      const std::string f = run.path("bench_detect.json");
      const json sm = run.bench.contains("speedup_from_meshes") ? run.bench["speedup_from_meshes"] : json::object();
      const double x = num(sm, "fcl_paper", f);
      fcl_card = std::isfinite(x);
      if (fcl_card) cards += card(fmt_x(x), "learned detection vs FCL", "paper: 21&times; (CPU)");
    }
    for (const ActiveRun& a : run.active) {  // the last round of each active run, when scored
      const json& rounds = active_rounds(a);
      if (rounds.empty()) continue;
      const json& r = rounds.back();
      const json& t = member(r, "test");
      const double c = num(t, "classify", a.file);
      if (!std::isfinite(c)) continue;
      const json& ap = member(t, "defer_applied");
      const double share = num(ap, "share", a.file), cc = num(ap, "classify", a.file);
      cards += card(fmt_pct(c), "active learning, " + fmt_int(num(r, "labels_used", a.file)) + " labels (" + esc(a.name) + ")",
                    std::isfinite(share) ? "cascade: " + fmt_pct(cc) + " with " + fmt_pct(share) + " sent to exact" : "");
    }
    if (run.has_run) {
      const auto it = run.run.find("summary");
      if (it != run.run.end() && it->is_object())
        cards += run_summary_cards(*it, run.has_eval, run.has_summary, fcl_card);
    }
    if (!cards.empty()) h += "<section id=\"key\" class=\"cards\">" + cards + "</section>\n";
  }

  const std::string no_viewer =
      "<div class=\"noviewer\">3D viewer unavailable: " + esc(res.viewer_note) + ".</div>";
  // Poses viewer
  {
    std::string b;
    if (shown.empty()) {
      b = missing_note("resolve/<id>_in.obj and resolve/<id>_out.obj");
    } else {
      b += "<div class=\"viewer-tools\"><div id=\"pose-buttons\" class=\"pills\">";
      for (size_t i = 0; i < shown.size(); ++i) {
        const ShownPose& p = shown[i];
        b += "<button data-pose=\"" + esc(p.id) + "\"" + (i == 0 ? " class=\"on\"" : "") + ">pose " +
             esc(p.id) + " <small>" + std::to_string(p.pairs_before) + "&rarr;" + std::to_string(p.pairs_after) +
             "</small></button>";
      }
      b += "</div><div class=\"toggles\"><label><input type=\"checkbox\" id=\"xray\"> x-ray</label>"
           "<label><input type=\"checkbox\" id=\"wire\"> wireframe</label>"
           "<button id=\"upaxis\" title=\"which coordinate axis points up\">up: auto</button>"
           "<button id=\"resetcam\">reset view</button></div></div>";
      b += res.viewer ? "<div class=\"view\" id=\"pose-view\"><div class=\"tag l\" id=\"tag-before\"></div>"
                        "<div class=\"tag r\" id=\"tag-after\"></div><div class=\"hint\">drag to rotate &middot; "
                        "scroll to zoom &middot; right-drag to pan</div></div>"
                      : no_viewer;
      b += "<p class=\"small\" id=\"pose-caption\"></p>";
    }
    h += section("viewer", "Resolved poses: before and after", b,
                 "Left: the colliding start pose; right: the response. Triangles in "
                 "<span class=\"red\">red</span> collide with another part of the body, as found "
                 "by the exact detector on the meshes shown. Use x-ray to see collisions inside "
                 "the body.");
  }
  // Domains
  {
    std::string b;
    if (domains_js.is_null()) b = missing_note("domains.ply");
    else if (res.viewer) b = "<div class=\"view\" id=\"domain-view\"><div class=\"hint\">drag to rotate</div></div>";
    else b = no_viewer;
    std::string lead =
        "The soft domain decomposition learned by the stage-1 autoencoder (paper Figure 2): each "
        "of the |Z<sub>0</sub>| latent domains has a colour, and a vertex mixes the colours by "
        "its attention weights M[k,i]. Each domain gets its own collision predictor.";
    if (has_model) b += stage1_block(model, run.path("model/model.json"));
    h += section("domains", "Domain decomposition (Figure 2)", b, lead);
  }
  h += evaluation_section(run, vertex_region.empty() ? region_note
                                                   : region_block(vertex_region, region_count, res.viewer, no_viewer));
  h += response_section(run, shown);
  h += timing_section(run);
  h += active_section(run);
  h += stages_section(run);
  // Files
  {
    std::string b = "<div class=\"split\"><div><h3>Used</h3><ul class=\"files\">";
    for (const std::string& f : run.found) b += "<li><code>" + esc(f) + "</code></li>";
    b += "</ul></div><div><h3>Missing</h3><ul class=\"files missing\">";
    if (run.missing.empty()) b += "<li>nothing</li>";
    for (const std::string& f : run.missing) b += "<li><code>" + esc(f) + "</code></li>";
    b += "</ul></div></div>";
    if (!res.warnings.empty()) {
      b += "<h3>Warnings</h3><ul>";
      for (const std::string& w : res.warnings) b += "<li>" + esc(w) + "</li>";
      b += "</ul>";
    }
    b += "<p class=\"small\">Run folder: <code>" + esc(fs::absolute(o.run).lexically_normal().string()) +
         "</code>. Rebuild this page with <code>lcollision report --run DIR</code>.";
    if (res.viewer) b += " 3D views: three.js r147 (MIT, see THREE_LICENSE), bundled; no network needed.";
    b += "</p>";
    h += section("files", "Run files", b);
  }
  h += "</main>\n<footer class=\"wrap\">lcollision &middot; LCollision (Tan, Pan, Manocha, AAAI 2021) re-implemented</footer>\n";
  h += "<script src=\"data.js\"></script>\n";
  if (res.viewer) h += "<script src=\"three.min.js\"></script>\n<script src=\"OrbitControls.js\"></script>\n";
  h += "<script>" + std::string(kReportJs) + "</script>\n</body></html>\n";
  res.index = (fs::path(out) / "index.html").string();
  write_text_atomic(res.index, h);

  res.found = run.found;
  res.missing = run.missing;
  res.poses_shown = int(shown.size());
  return res;
}

}  // namespace lcol
