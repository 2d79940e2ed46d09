// The HTML report of a run folder: a fixture run (tiny tube meshes, every run file), the page
// sections and embedded data, missing files, typed errors on bad JSON, the CLI command, and
// the page opened in headless Chromium (3D views rendered, no script error, a screenshot).
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <map>
#include <set>
#include <sstream>

#include "../common/cli.h"
#include "../common/temp_dir.h"
#include "../common/tube_family.h"
#include "collision/contacts.h"
#include "collision/self_collision.h"
#include "mesh/errors.h"
#include "mesh/hash.h"
#include "mesh/io.h"
#include "report/html_report.h"
#include "report/plots.h"

using namespace lcol;
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void put(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
}
bool has(const std::string& s, const std::string& what) { return s.find(what) != std::string::npos; }

// window.LCOL_DATA of a report's data.js.
json report_data(const std::string& out) {
  std::string s = slurp(out + "/data.js");
  const size_t a = s.find('{'), b = s.rfind('}');
  if (a == std::string::npos || b == std::string::npos) return nullptr;
  return json::parse(s.substr(a, b - a + 1));
}

// Standard base64 (no line breaks) back to bytes.
std::string unbase64(const std::string& in) {
  static const std::string abc = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  unsigned acc = 0;
  int bits = 0;
  for (char ch : in) {
    if (ch == '=') break;
    const size_t v = abc.find(ch);
    if (v == std::string::npos) continue;
    acc = (acc << 6) | unsigned(v);
    bits += 6;
    if (bits >= 8) out.push_back(char((acc >> (bits -= 8)) & 0xff));
  }
  return out;
}

// A run folder as `lcollision demo` writes it, on the tube family: pose "in" is pinched
// through itself (self-colliding), pose "out" is the same tube unpinched (collision-free).
struct Fixture {
  std::string dir;
  std::vector<std::string> ids = {"2", "8"};
};

Fixture make_run(const std::string& name, bool everything = true) {
  Fixture fx;
  fx.dir = test::fresh_temp_dir(name);
  const test::Family pinched = test::tube_family(9, 1.0, 1.8), plain = test::tube_family(9, 1.0, 0.0);
  const Faces& F = plain.rest.F;
  const SelfCollisionDetector det(F, plain.rest.V);
  json poses = json::array();
  fs::create_directories(fx.dir + "/resolve");
  for (const std::string& id : fx.ids) {
    // pinch = 1.8 (0.5 + 0.5 sin(0.9 p)): p = 2 and 8 are pinched well past the axis
    const int p = std::stoi(id);
    EXPECT_TRUE(det.collides(pinched.poses[size_t(p)])) << id;
    EXPECT_FALSE(det.collides(plain.poses[size_t(p)])) << id;
    write_obj(fx.dir + "/resolve/" + id + "_in.obj", pinched.poses[size_t(p)], F);
    write_obj(fx.dir + "/resolve/" + id + "_out.obj", plain.poses[size_t(p)], F);
    poses.push_back({{"id", id}, {"certified", true}, {"solver_success", true},
                     {"classifier_success", true}, {"iterations", 4 + p}, {"ms", 12.5},
                     {"rounds", 1}, {"energy_before", 0.25}, {"energy_after", 0.0},
                     {"pairs_before", det.detect(pinched.poses[size_t(p)]).pairs.size()},
                     {"pairs_after", 0}, {"drift_mm", 80.0}});
  }
  put(fx.dir + "/resolve/poses.json", poses.dump(1));
  if (!everything) return fx;
  put(fx.dir + "/run.json", json{{"name", "tube fixture"}, {"mesh", "tube"},
                                 {"vertices", plain.rest.V.rows()}, {"faces", F.rows()}, {"z0", 3},
                                 {"stages", {{"train-embedding", 12.5}, {"augment", 30.25}, {"resolve", 2.0}}},
                                 {"summary", {{"classify", 0.875}, {"certified_rate", 1.0}}}}
                                .dump());
  put(fx.dir + "/evaluate.json",
      json{{"variant", "ours"}, {"activation", "relu"}, {"split", "validation"}, {"samples", 3000},
           {"mse", 1.5e-9}, {"mse_norm", 7.25e-4}, {"domain_mse_norm", 2e-4}, {"rank", 5.5e-3},
           {"rank_accuracy", 0.91}, {"classify", 0.875}, {"fp_rate", 0.07}, {"fn_rate", 0.055},
           {"collision_share", 0.6}, {"confusion", {{1100, 100}, {275, 1525}}},
           {"defer", {{"accuracy_target", 0.97}, {"fn_target", 0.02}, {"lo", 0.2}, {"hi", nullptr},
                      {"share", 0.3125}, {"classify", 0.97}, {"fp_rate", 0.0}, {"fn_rate", 0.01}}},
           {"misses", {{"colliding", 1800}, {"missed", 275},
                       {"by_energy", {{{"energy_lo", 1e-6}, {"energy_hi", 4e-4}, {"colliding", 450}, {"missed", 200}, {"fn_rate", 0.4444}},
                                      {{"energy_lo", 4e-4}, {"energy_hi", 0.01}, {"colliding", 1350}, {"missed", 75}, {"fn_rate", 0.0556}}}},
                       {"depth_median", 0.03}, {"missed_depth_median", 0.009}, {"missed_depth_max", 0.05},
                       {"missed_single_pair", 0.07}}},
           // R = 2: types (0,0), (0,1), (1,1).
           {"contact_types", {{"regions", 2}, {"types", 3}, {"samples", 3000}, {"types_present", 2},
                              {"recall", 285.0 / 350}, {"precision", 285.0 / 305}, {"exact_sets", 0.8},
                              {"exact_sets_colliding", 0.7}, {"positives", {300, 0, 50}},
                              {"predicted", {280, 5, 20}}, {"hits", {270, 0, 15}}}},
           {"energy_scale", 1e-4}, {"rank_alpha", 0.5}, {"units", "..."}}
          .dump());
  put(fx.dir + "/tables.json",
      json{{"rows", {{{"dataset", "scape"}, {"variant", "ours"}, {"samples", 50000}, {"mse", 7e-4},
                      {"rank", 6e-3}, {"classify", 0.83}, {"fp_rate", 0.1}, {"fn_rate", 0.07},
                      {"train_s", 321.0}}}}}
          .dump());
  put(fx.dir + "/bench_detect.json",
      json{{"samples", 15000}, {"batch", 500}, {"learned_s", 1.5}, {"learned_samples_per_s", 10000},
           {"decode_s", 20.0}, {"exact", {{"ours_s", 9.0}, {"fcl_paper_s", 900.0}, {"fcl_self_s", 80.0}}},
           {"speedup_from_meshes", {{"ours", 6.0}, {"fcl_paper", 600.0}, {"fcl_self", 53.3}}},
           {"speedup_from_latent", {{"ours", 19.3}, {"fcl_paper", 613.0}, {"fcl_self", 66.7}}},
           {"flops_per_sample", 3.1e6}, {"sgemm_gflops", 50.0}, {"roofline_share", 0.4}}
          .dump());
  put(fx.dir + "/resolve/summary.json",
      json{{"poses", 2}, {"solver_success_rate", 1.0}, {"certified_rate", 1.0},
           {"classifier_success_rate", 1.0}, {"energy_decrease", 1.0}, {"drift_mm", 80.0},
           {"median_iterations", 9}, {"median_ms", 12.5}, {"mean_iterations", 9}, {"mean_ms", 12.5}}
          .dump());
  write_text_atomic(fx.dir + "/resolve/fig4_iterations_time.svg",
                    histogram2d_svg(Histogram2D::of({7, 11}, {12.5, 12.5}, 4, 4, 0, 12, 0, 20),
                                    "Iterations and time", "iterations", "ms"));
  write_text_atomic(fx.dir + "/resolve/fig5_energy_change.svg",
                    histogram_svg(Histogram::of({-1, -1}, 10, -1, 0), "Energy change", "relative change"));
  // Domains: 3 bands along the tube.
  std::vector<std::array<unsigned char, 3>> colours;
  for (Eigen::Index i = 0; i < plain.rest.V.rows(); ++i) {
    const double z = plain.rest.V(i, 2);
    colours.push_back(z < 1.5 ? std::array<unsigned char, 3>{230, 60, 40}
                      : z < 3 ? std::array<unsigned char, 3>{40, 170, 90}
                              : std::array<unsigned char, 3>{50, 90, 230});
  }
  write_ply_vertex_colours(fx.dir + "/domains.ply", plain.rest.V, F, colours);
  fs::create_directories(fx.dir + "/model");
  write_obj(fx.dir + "/model/reference.obj", plain.rest.V, F);
  put(fx.dir + "/model/model.json",
      json{{"z0", 3}, {"latent_dim", 15},
           {"report", {{"domain_sizes", {30, 26, 26}}, {"mean_max_attention", 0.8}, {"pca_dims", 15},
                       {"train", {{"poses", 8}, {"level1_mm", 50.0}, {"bilevel_mm", 9.5}, {"pca_mm", 8.0}}}}}}
          .dump());
  return fx;
}

ReportOptions options_for(const Fixture& fx) {
  ReportOptions o;
  o.run = fx.dir;
  o.three_dir = bundled_three_dir();
  return o;
}

}  // namespace

TEST(Report, Base64MatchesTheStandardVectors) {
  EXPECT_EQ(base64("", 0), "");
  EXPECT_EQ(base64("f", 1), "Zg==");
  EXPECT_EQ(base64("fo", 2), "Zm8=");
  EXPECT_EQ(base64("foo", 3), "Zm9v");
  EXPECT_EQ(base64("foobar", 6), "Zm9vYmFy");
  const unsigned char hi[3] = {0xff, 0xfe, 0x00};
  EXPECT_EQ(base64(hi, 3), "//4A");
}

TEST(Report, PlyVertexColoursRoundTrip) {
  const std::string d = test::fresh_temp_dir("report_ply");
  const test::Family fam = test::tube_family(1);
  std::vector<std::array<unsigned char, 3>> c;
  for (Eigen::Index i = 0; i < fam.rest.V.rows(); ++i)
    c.push_back({(unsigned char)(i % 256), (unsigned char)(3 * i % 256), (unsigned char)(255 - i % 256)});
  for (bool ascii : {false, true}) {
    const std::string p = d + (ascii ? "/a.ply" : "/b.ply");
    write_ply_vertex_colours(p, fam.rest.V, fam.rest.F, c, ascii);
    const ColouredMesh m = read_ply_coloured(p);
    EXPECT_EQ(m.V.rows(), fam.rest.V.rows());
    EXPECT_EQ(m.F, fam.rest.F);
    EXPECT_EQ(m.colours, c) << (ascii ? "ascii" : "binary");
  }
  write_ply(d + "/plain.ply", fam.rest.V, fam.rest.F);
  EXPECT_TRUE(read_ply_coloured(d + "/plain.ply").colours.empty());
  // Float colours in [0, 1], an element before the vertices.
  put(d + "/f.ply",
      "ply\nformat ascii 1.0\nelement note 1\nproperty int x\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nproperty float red\nproperty float green\nproperty float blue\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n7\n0 0 0 1 0 0.5\n"
      "1 0 0 0 1 0\n0 1 0 0 0 1\n3 0 1 2\n");
  const ColouredMesh f = read_ply_coloured(d + "/f.ply");
  ASSERT_EQ(f.colours.size(), 3u);
  EXPECT_EQ(f.colours[0], (std::array<unsigned char, 3>{255, 0, 128}));
  EXPECT_EQ(f.colours[2], (std::array<unsigned char, 3>{0, 0, 255}));
}

TEST(Report, FullRunHasEverySection) {
  const Fixture fx = make_run("report_full");
  const ReportSummary s = write_report(options_for(fx));
  const std::string out = fx.dir + "/report";
  EXPECT_EQ(s.index, out + "/index.html");
  ASSERT_TRUE(fs::is_regular_file(out + "/index.html"));
  ASSERT_TRUE(fs::is_regular_file(out + "/data.js"));
  EXPECT_EQ(s.poses_shown, 2);
  EXPECT_GT(s.domain_vertices, 0);
  EXPECT_TRUE(s.warnings.empty());
  EXPECT_TRUE(s.missing.empty()) << s.missing[0];
  for (const auto& e : fs::directory_iterator(out))  // atomic writes leave no .tmp behind
    EXPECT_NE(e.path().extension(), ".tmp") << e.path();

  const std::string h = slurp(out + "/index.html");
  for (const char* id : {"id=\"key\"", "id=\"viewer\"", "id=\"pose-view\"", "id=\"domains\"",
                         "id=\"domain-view\"", "id=\"evaluation\"", "class=\"confusion\"",
                         "id=\"response\"", "id=\"timing\"", "id=\"stages\"", "id=\"files\""}) {
    if (!s.viewer && (std::string(id) == "id=\"pose-view\"" || std::string(id) == "id=\"domain-view\"")) continue;
    EXPECT_TRUE(has(h, id)) << id;
  }
  EXPECT_TRUE(has(h, "tube fixture"));
  EXPECT_TRUE(has(h, "82.8%"));    // paper CLASSIFY beside ours
  EXPECT_TRUE(has(h, "87.5%"));    // ours
  EXPECT_TRUE(has(h, "31.2%") || has(h, "31.3%"));  // share deferred to the exact detector
  EXPECT_TRUE(has(h, "85.6%"));    // paper response success
  EXPECT_TRUE(has(h, "80.9%"));    // paper energy decrease
  EXPECT_TRUE(has(h, "600&times;"));  // learned vs FCL
  EXPECT_TRUE(has(h, "1&#8201;525"));  // confusion tp
  EXPECT_TRUE(has(h, "Missed collisions by depth"));
  EXPECT_TRUE(has(h, "0.02 &ndash; 0.1"));  // sqrt of the second group's energies
  EXPECT_TRUE(has(h, "44.4%"));
  // Contact types: two region heat maps (4 + 3 cells: (0,1) never occurs, so it is blank in
  // both) and the most missed types, (1,1) (35 of 50) before (0,0) (30 of 300).
  EXPECT_TRUE(has(h, "<h3 id=\"contact-types\">Contact types</h3>"));
  EXPECT_TRUE(has(h, "recall 81.4%, precision 93.4%"));
  EXPECT_TRUE(has(h, "regions 0 and 0: 300 codes (10.0%)"));
  EXPECT_TRUE(has(h, "regions 1 and 1: 30.0% of 50 found"));
  EXPECT_FALSE(has(h, "regions 0 and 1:"));
  {
    const size_t a = h.find("<th>1 &ndash; 1</th>"), b = h.find("<th>0 &ndash; 0</th>");
    ASSERT_NE(a, std::string::npos);
    ASSERT_NE(b, std::string::npos);
    EXPECT_LT(a, b);
  }
  EXPECT_TRUE(has(h, "class=\"legend\""));  // domain legend from model.json
  EXPECT_TRUE(has(h, "9.5"));                 // stage-1 bilevel error
  EXPECT_TRUE(has(h, "class=\"bar\""));   // Figure 5 inline
  EXPECT_TRUE(has(h, "class=\"cell\""));  // Figure 4 inline
  EXPECT_FALSE(has(h, "<?xml"));
  EXPECT_FALSE(has(h, "Not in this run"));
  EXPECT_FALSE(has(h, "src=\"http") || has(h, "src=\"//") || has(h, "href=\"http"));  // no CDN
  EXPECT_FALSE(has(h, "type=\"module\""));  // file:// blocks module imports
  EXPECT_EQ(s.viewer, fs::is_regular_file(out + "/three.min.js"));
  if (s.viewer) {
    EXPECT_TRUE(fs::is_regular_file(out + "/OrbitControls.js"));
    EXPECT_TRUE(has(h, "<script src=\"three.min.js\"></script>"));
  } else {
    EXPECT_TRUE(has(h, "3D viewer unavailable"));
  }

  // Embedded meshes: the exact detector's colliding triangles, none after the response.
  const json d = report_data(out);
  ASSERT_TRUE(d.is_object());
  ASSERT_EQ(d["poses"].size(), 2u);
  ASSERT_EQ(d["topologies"].size(), 1u);  // one topology shared by poses and domains
  const test::Family pinched = test::tube_family(9, 1.0, 1.8);
  const SelfCollisionDetector det(pinched.rest.F, pinched.rest.V);
  for (const json& p : d["poses"]) {
    const CollisionResult r = det.detect(pinched.poses[size_t(std::stoi(p["id"].get<std::string>()))]);
    std::set<int> tris;
    for (const auto& pr : r.pairs) tris.insert(pr[0]), tris.insert(pr[1]);
    EXPECT_EQ(p["before"]["pairs"].get<size_t>(), r.pairs.size());
    EXPECT_EQ(p["before"]["nhits"].get<size_t>(), tris.size());
    EXPECT_GT(tris.size(), 0u);
    EXPECT_EQ(p["after"]["pairs"], 0);
    EXPECT_EQ(p["after"]["nhits"], 0);
    EXPECT_TRUE(p["certified"].get<bool>());
    // 4 bytes per coordinate, base64
    EXPECT_EQ(p["before"]["v"].get<std::string>().size(), size_t((pinched.rest.V.rows() * 12 + 2) / 3 * 4));
  }
  EXPECT_TRUE(d["domains"]["coloured"].get<bool>());
  // The contact regions (R = 2, from evaluate.json) on the model's reference: each vertex has
  // its region's colour (one per region, distinct), the legend counts each region's vertices,
  // and the view sits with the contact types.
  {
    const test::Family plain = test::tube_family(9, 1.0, 0.0);
    const ContactRegions cr(plain.rest.V, plain.rest.F, 2);
    ASSERT_TRUE(d["regions"].is_object());
    EXPECT_EQ(d["regions"]["topology"], 0);  // the poses' and domains' topology
    EXPECT_EQ(d["regions"]["regions"], 2);
    EXPECT_EQ(d["regions"]["v"], d["domains"]["v"]);  // the same reference positions
    const std::string rgb = unbase64(d["regions"]["c"].get<std::string>());
    ASSERT_EQ(rgb.size(), 3 * cr.vertex_region().size());
    std::map<int, std::string> colour;
    int count[2] = {0, 0};
    for (size_t i = 0; i < cr.vertex_region().size(); ++i) {
      const int r = cr.vertex_region()[i];
      ++count[r];
      const auto [it, fresh] = colour.emplace(r, rgb.substr(3 * i, 3));
      EXPECT_EQ(it->second, rgb.substr(3 * i, 3)) << "vertex " << i;
    }
    ASSERT_EQ(colour.size(), 2u);
    EXPECT_NE(colour[0], colour[1]);
    EXPECT_TRUE(has(h, "id=\"contact-regions\""));
    EXPECT_TRUE(has(h, "</i>0 <small>" + std::to_string(count[0]) + " v</small>"));
    EXPECT_TRUE(has(h, "</i>1 <small>" + std::to_string(count[1]) + " v</small>"));
    EXPECT_EQ(has(h, "id=\"region-view\""), s.viewer);
    EXPECT_LT(h.find("id=\"contact-types\""), h.find("id=\"contact-regions\""));
  }

  // --poses limits the 3D selection; --out elsewhere.
  ReportOptions o = options_for(fx);
  o.max_poses = 1;
  o.out = fx.dir + "/other";
  EXPECT_EQ(write_report(o).poses_shown, 1);
  EXPECT_EQ(report_data(o.out)["poses"].size(), 1u);
}

// The contact regions need the model's reference: without it a note says so; with more
// regions than the reference has vertices, a warning (and no view); never a crash.
// A `resolve --sequence` run in RUN/resolve: its figures beside the response's and its
// fig_sequence.svg; a run without them shows neither and does not miss them.
TEST(Report, ASequenceRunShowsItsFramesFigures) {
  const Fixture plain = make_run("report_no_sequence");
  const ReportSummary ps = write_report(options_for(plain));
  const std::string ph = slurp(plain.dir + "/report/index.html");
  EXPECT_FALSE(has(ph, "frames of one animation"));
  EXPECT_FALSE(has(ph, "Along the animation"));
  for (const std::string& m : ps.missing) EXPECT_EQ(m.find("fig_sequence"), std::string::npos) << m;

  const Fixture fx = make_run("report_sequence");
  json sum = json::parse(slurp(fx.dir + "/resolve/summary.json"));
  sum["sequence"] = {{"frames", 7}, {"given_anchor_rate", 0.25}, {"correction_jump_mm", 1.25},
                     {"correction_jump_mm_median", 1.0}, {"correction_jump_mm_max", 3.5},
                     {"correction_jump_max_id", "4"}, {"acceleration_in_mm", 5.5}, {"acceleration_out_mm", 5.75},
                     {"smooth", {{"frames_changed", 6}, {"correction_jump_mm_unsmoothed", 2.5}}}};
  write_text_atomic(fx.dir + "/resolve/summary.json", sum.dump());
  LineSeries size{"correction", "#4a7bd0", {0, 1, 2}, {0.0, 2.0, 0.5}};
  write_text_atomic(fx.dir + "/resolve/fig_sequence.svg", line_plot_svg({size}, LinePlotOptions{}));
  // A free frame before the colliding ones, answered as it is: the 3D view shows the
  // colliding frames first.
  json poses = json::parse(slurp(fx.dir + "/resolve/poses.json"));
  json free_frame = poses[0];
  free_frame["id"] = "free", free_frame["pairs_before"] = 0, free_frame["energy_before"] = 0.0;
  poses.insert(poses.begin(), free_frame);
  write_text_atomic(fx.dir + "/resolve/poses.json", poses.dump());
  const std::string out0 = slurp(fx.dir + "/resolve/" + fx.ids[0] + "_out.obj");
  write_text_atomic(fx.dir + "/resolve/free_in.obj", out0);
  write_text_atomic(fx.dir + "/resolve/free_out.obj", out0);
  ReportOptions o = options_for(fx);
  o.max_poses = int(fx.ids.size());
  const ReportSummary s = write_report(o);
  EXPECT_EQ(s.poses_shown, int(fx.ids.size()));
  const std::string h = slurp(fx.dir + "/report/index.html");
  EXPECT_TRUE(has(h, "frames of one animation"));
  EXPECT_TRUE(has(h, "1.25 / 3.5 mm"));
  EXPECT_TRUE(has(h, "5.75 / 5.5 mm"));
  EXPECT_TRUE(has(h, "6; 2.5 mm"));
  EXPECT_TRUE(has(h, "Along the animation"));
  EXPECT_TRUE(has(h, "alt=\"fig_sequence.svg\""));  // the figure, inlined as a data URL
  EXPECT_NE(std::find(s.found.begin(), s.found.end(), "resolve/fig_sequence.svg"), s.found.end());
  EXPECT_EQ(std::find(s.found.begin(), s.found.end(), "resolve/free_in.obj"), s.found.end());
  for (const std::string& id : fx.ids)
    EXPECT_NE(std::find(s.found.begin(), s.found.end(), "resolve/" + id + "_in.obj"), s.found.end()) << id;
}

TEST(Report, ContactRegionsWithoutTheirReference) {
  Fixture fx = make_run("report_regions");
  fs::remove(fx.dir + "/model/reference.obj");
  ReportSummary s = write_report(options_for(fx));
  std::string h = slurp(fx.dir + "/report/index.html");
  EXPECT_TRUE(has(h, "<h3 id=\"contact-types\">Contact types</h3>"));
  EXPECT_TRUE(has(h, "model/reference.obj (the mesh the contact regions are drawn on)"));
  EXPECT_FALSE(has(h, "id=\"contact-regions\""));
  EXPECT_TRUE(report_data(fx.dir + "/report")["regions"].is_null());
  // A reference with fewer vertices than regions: a triangle, R = 4 (10 types).
  fx = make_run("report_regions_small");
  Vertices V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Faces F(1, 3);
  F << 0, 1, 2;
  write_obj(fx.dir + "/model/reference.obj", V, F);
  json e = json::parse(slurp(fx.dir + "/evaluate.json"));
  e["contact_types"] = {{"regions", 4}, {"types", 10}, {"samples", 5}, {"types_present", 1}, {"recall", 1.0},
                        {"precision", 1.0}, {"exact_sets", 1.0}, {"exact_sets_colliding", 1.0},
                        {"positives", {1, 0, 0, 0, 0, 0, 0, 0, 0, 0}}, {"predicted", {1, 0, 0, 0, 0, 0, 0, 0, 0, 0}},
                        {"hits", {1, 0, 0, 0, 0, 0, 0, 0, 0, 0}}};
  put(fx.dir + "/evaluate.json", e.dump());
  s = write_report(options_for(fx));
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_TRUE(has(s.warnings[0], "4 contact regions, more than the 3 vertices"));
  h = slurp(fx.dir + "/report/index.html");
  EXPECT_FALSE(has(h, "id=\"contact-regions\""));
  EXPECT_TRUE(report_data(fx.dir + "/report")["regions"].is_null());
}

// The key-figure section of a report page.
std::string key_section(const std::string& h) {
  const size_t a = h.find("id=\"key\"");
  if (a == std::string::npos) return "";
  return h.substr(a, h.find("</section>", a) - a);
}
std::string card_html(const std::string& value, const std::string& label) {
  return "<div class=\"value\">" + value + "</div><div class=\"label\">" + label + "</div>";
}

TEST(Report, RunSummaryCardsHaveUnitsAndLeaveOutTheHeadline) {
  const Fixture fx = make_run("report_summary_cards");
  put(fx.dir + "/run.json",
      json{{"name", "tube fixture"},
           {"summary", {{"classify", 0.8444}, {"fp_rate", 0.7655}, {"certified_rate", 1.0},
                        {"classifier_success", 1.0}, {"certified_by_rounds_rate", 0.5},
                        {"drift_mm", 116.2376}, {"median_ms", 345.585}, {"learned_us_per_sample", 99.7152},
                        {"speedup_vs_fcl_paper", 3782.9}, {"speedup_vs_exact", 53.95},
                        {"custom_count", 3}, {"note", "a<b"}}}}
          .dump());
  const std::string out = fx.dir + "/report";
  write_report(options_for(fx));
  std::string k = key_section(slurp(out + "/index.html"));
  ASSERT_FALSE(k.empty());
  EXPECT_TRUE(has(k, card_html("50.0%", "responses certified by the learned rounds")));
  EXPECT_TRUE(has(k, card_html("116.2 mm", "mean vertex drift of a response")));
  EXPECT_TRUE(has(k, card_html("345.6 ms", "median time per response")));
  EXPECT_TRUE(has(k, card_html("99.72 &micro;s", "learned detection per pose")));
  EXPECT_TRUE(has(k, card_html("54&times;", "learned detection vs the exact detector")));
  EXPECT_TRUE(has(k, card_html("3", "custom count")));  // unknown keys as they are
  EXPECT_TRUE(has(k, card_html("a&lt;b", "note")));
  // In the order of the demo's figures (not the keys' alphabetical one), the unknown ones last.
  EXPECT_LT(k.find("by the learned rounds"), k.find("mean vertex drift"));
  EXPECT_LT(k.find("mean vertex drift"), k.find("median time per response"));
  EXPECT_LT(k.find("vs the exact detector"), k.find("custom count"));
  // The headline cards (evaluate.json, resolve/summary.json, bench_detect.json) are not repeated.
  EXPECT_FALSE(has(k, "84.4%"));
  EXPECT_FALSE(has(k, "3783&times;"));
  EXPECT_FALSE(has(k, "<div class=\"label\">classify</div>"));
  EXPECT_FALSE(has(k, "<div class=\"label\">certified rate</div>"));
  EXPECT_EQ(k.find("responses certified collision-free"), k.rfind("responses certified collision-free"));
  // Without those files the run's own figures take their place, as percentages.
  fs::remove(fx.dir + "/evaluate.json");
  fs::remove(fx.dir + "/bench_detect.json");
  write_report(options_for(fx));
  k = key_section(slurp(out + "/index.html"));
  EXPECT_TRUE(has(k, card_html("84.4%", "collision classification accuracy")));
  EXPECT_TRUE(has(k, card_html("76.5%", "false positives")) || has(k, card_html("76.6%", "false positives")));
  EXPECT_TRUE(has(k, card_html("3783&times;", "learned detection vs FCL")));
  EXPECT_EQ(k.find("responses certified collision-free"), k.rfind("responses certified collision-free"));
}

// data.js and index.html are two atomic writes: the page records the hash of the data it was
// built with and data.js carries its own, so a data.js of another build is detectable (the
// browser test checks that the page refuses it).
TEST(Report, PageAndDataCarryTheHashOfTheData) {
  const Fixture fx = make_run("report_data_id");
  const std::string out = fx.dir + "/report";
  write_report(options_for(fx));
  auto ids = [](const std::string& dir) {
    const std::string js = slurp(dir + "/data.js"), h = slurp(dir + "/index.html");
    const std::string head = "window.LCOL_DATA = ", tail = ";\nwindow.LCOL_DATA_ID = \"";
    const size_t a = js.find(head), b = js.find(tail);
    EXPECT_EQ(a, 0u);
    EXPECT_NE(b, std::string::npos);
    Fnv1a64 hash;
    const std::string text = js.substr(a + head.size(), b - a - head.size());
    hash.add(text.data(), text.size());
    const std::string data_id = js.substr(b + tail.size(), 16);
    EXPECT_EQ(data_id, hash.hex()) << "data.js's id is the FNV-1a 64 of its data";
    EXPECT_EQ(js.substr(b + tail.size() + 16), "\";\n");
    const std::string mark = "data-lcol-data=\"";
    const size_t m = h.find(mark);
    EXPECT_NE(m, std::string::npos);
    return std::make_pair(data_id, m == std::string::npos ? std::string() : h.substr(m + mark.size(), 16));
  };
  const auto [d1, p1] = ids(out);
  EXPECT_EQ(d1, p1);
  // Other data, another id (a run renamed); the same data, the same id.
  put(fx.dir + "/run.json", json{{"name", "renamed fixture"}}.dump());
  write_report(options_for(fx));
  const auto [d2, p2] = ids(out);
  EXPECT_EQ(d2, p2);
  EXPECT_NE(d2, d1);
  write_report(options_for(fx));
  EXPECT_EQ(ids(out).first, d2);
}

// bench_detect.json without the learned time: its ratios have no base, so the learned row
// shows no "1x" beside its missing time.
TEST(Report, TimingWithoutTheLearnedTimeShowsNoRatioBase) {
  const Fixture fx = make_run("report_timing_null");
  json b = json::parse(slurp(fx.dir + "/bench_detect.json"));
  auto learned_row = [&] {
    const std::string h = slurp(fx.dir + "/report/index.html");
    const size_t a = h.find("<tr class=\"hl\"><th>learned detector (batch");
    EXPECT_NE(a, std::string::npos);
    return a == std::string::npos ? std::string() : h.substr(a, h.find("</tr>", a) - a);
  };
  write_report(options_for(fx));
  EXPECT_TRUE(has(learned_row(), "1&times;"));
  b["learned_s"] = nullptr;
  put(fx.dir + "/bench_detect.json", b.dump());
  write_report(options_for(fx));
  const std::string row = learned_row();
  EXPECT_FALSE(has(row, "1&times;")) << row;
  EXPECT_TRUE(has(row, "&mdash;")) << row;
}

// $LCOL_THREE_DIR is taken as it is: without the files there the report has no viewer and
// says which file is missing where, instead of silently copying three.js from elsewhere.
TEST(Report, ThreeDirFromTheEnvironmentIsTakenAsItIs) {
  const Fixture fx = make_run("report_three_env");
  const std::string env = test::fresh_temp_dir("report_three_env_dir");
  setenv("LCOL_THREE_DIR", env.c_str(), 1);
  EXPECT_EQ(bundled_three_dir(), env);
  ReportOptions o = options_for(fx);
  o.three_dir = bundled_three_dir();
  ReportSummary s = write_report(o);
  EXPECT_FALSE(s.viewer);
  EXPECT_TRUE(has(s.viewer_note, "three.js is not at " + env)) << s.viewer_note;
  EXPECT_TRUE(has(s.viewer_note, "no build/three.min.js and no examples/js/controls/OrbitControls.js")) << s.viewer_note;
  put(env + "/build/three.min.js", "// three");
  s = write_report(o);
  EXPECT_FALSE(s.viewer);
  EXPECT_TRUE(has(s.viewer_note, "(no examples/js/controls/OrbitControls.js there)")) << s.viewer_note;
  unsetenv("LCOL_THREE_DIR");
  EXPECT_NE(bundled_three_dir(), env);
}

TEST(Report, EmptyRunSaysWhatIsMissing) {
  const std::string dir = test::fresh_temp_dir("report_empty");
  ReportOptions o;
  o.run = dir;
  const ReportSummary s = write_report(o);
  EXPECT_EQ(s.poses_shown, 0);
  const std::set<std::string> missing(s.missing.begin(), s.missing.end());
  for (const char* f : {"run.json", "evaluate.json", "bench_detect.json", "resolve/summary.json",
                        "resolve/poses.json", "domains.ply", "resolve/fig4_iterations_time.svg"})
    EXPECT_TRUE(missing.count(f)) << f;
  const std::string h = slurp(dir + "/report/index.html");
  EXPECT_TRUE(has(h, "Not in this run"));
  EXPECT_TRUE(has(h, "evaluate.json"));
  // Only the meshes (no JSON): the poses are found from the OBJ files.
  const Fixture fx = make_run("report_meshes_only", false);
  fs::remove(fx.dir + "/resolve/poses.json");
  o.run = fx.dir;
  EXPECT_EQ(write_report(o).poses_shown, 2);
}

TEST(Report, BadInputIsATypedErrorNamingTheFile) {
  const Fixture fx = make_run("report_bad");
  ReportOptions o = options_for(fx);
  put(fx.dir + "/evaluate.json", "{\n  \"classify\": 0.8,\n  oops\n}");
  try {
    write_report(o);
    ADD_FAILURE() << "no error";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.file(), fx.dir + "/evaluate.json");
    EXPECT_EQ(e.line(), 3);
    EXPECT_TRUE(has(e.what(), "malformed JSON")) << e.what();
  }
  put(fx.dir + "/evaluate.json", "{\"classify\": \"high\"}");
  EXPECT_THROW(write_report(o), ParseError);
  put(fx.dir + "/evaluate.json", "[1, 2]");
  EXPECT_THROW(write_report(o), ParseError);
  // Contact figures of the wrong length for their R, or negative counts.
  put(fx.dir + "/evaluate.json", R"({"contact_types": {"regions": 3, "samples": 10, "positives": [1, 2, 3],
                                     "predicted": [1, 2, 3], "hits": [1, 2, 3]}})");
  EXPECT_THROW(write_report(o), ParseError);
  put(fx.dir + "/evaluate.json", R"({"contact_types": {"regions": 1, "samples": 10, "positives": [-1],
                                     "predicted": [1], "hits": [1]}})");
  EXPECT_THROW(write_report(o), ParseError);
  fs::remove(fx.dir + "/evaluate.json");
  put(fx.dir + "/resolve/poses.json", "{\"id\": 1}");
  EXPECT_THROW(write_report(o), ParseError);
  fs::remove(fx.dir + "/resolve/poses.json");  // the OBJ files are found by name
  put(fx.dir + "/resolve/2_out.obj", "v 0 0 0\nf 1 2 3\n");
  EXPECT_THROW(write_report(o), ParseError);
  o.run = fx.dir + "/nope";
  EXPECT_THROW(write_report(o), IoError);
}

// What a run folder holds cannot act in the page or break it: a script in a figure SVG does
// not run (the figures are images of data: URLs, never pasted in), names that are not UTF-8
// are replaced, ids that name another folder are skipped, a number beyond double is a
// ParseError naming the file, and an --out that is a file is an IoError.
TEST(Report, RunFilesCannotActInThePage) {
  const Fixture fx = make_run("report_hostile");
  const std::string fig = fx.dir + "/resolve/fig4_iterations_time.svg";
  put(fig, "<svg xmlns=\"http://www.w3.org/2000/svg\"><script>document.documentElement.dataset.pwned=1</script>"
           "<rect width=\"4\" height=\"4\"/></svg>");
  ReportOptions o = options_for(fx);
  write_report(o);
  std::string h = slurp(fx.dir + "/report/index.html");
  EXPECT_FALSE(has(h, "pwned"));
  EXPECT_TRUE(has(h, "data:image/svg+xml;base64,"));
  // Non-UTF-8 bytes in the run's name and in a pose id; an id naming the parent folder.
  const Fixture fb = make_run("report_r\xff\xfeun");
  const std::string bad_name = fb.dir;
  nlohmann::json run = nlohmann::json::parse(slurp(bad_name + "/run.json"));
  run.erase("name");
  put(bad_name + "/run.json", run.dump());
  const nlohmann::json poses = nlohmann::json::parse(slurp(bad_name + "/resolve/poses.json"));
  const std::string first = poses[0]["id"];
  for (const char* end : {"_in.obj", "_out.obj"}) {
    fs::copy_file(bad_name + "/resolve/" + first + end, bad_name + "/resolve/p\xe9" + end);
    fs::copy_file(bad_name + "/resolve/" + first + end, bad_name + "/x" + end);
  }
  nlohmann::json up = poses[0];
  up["id"] = "../x";
  put(bad_name + "/resolve/poses.json", nlohmann::json::array({up, poses[0]}).dump());
  ReportOptions ob = options_for(fb);
  EXPECT_EQ(write_report(ob).poses_shown, 1);  // "../x" is skipped
  EXPECT_FALSE(has(slurp(bad_name + "/report/data.js"), "../x"));
  // Without poses.json the ids come from the file names, here not UTF-8.
  fs::remove(bad_name + "/resolve/poses.json");
  for (const auto& e : fs::directory_iterator(bad_name + "/resolve"))
    if (e.path().extension() == ".obj" && e.path().filename().string().rfind("p\xe9", 0) != 0) fs::remove(e.path());
  EXPECT_EQ(write_report(ob).poses_shown, 1);
  h = slurp(bad_name + "/report/data.js");
  EXPECT_TRUE(has(h, "\xef\xbf\xbd"));
  // A resolve run writing resolve/ meanwhile (its pending index): a warning says so.
  EXPECT_TRUE(write_report(o).warnings.empty());
  put(fx.dir + "/resolve/poses.pending.json", "[\"0\"]");
  const ReportSummary sp = write_report(o);
  ASSERT_EQ(sp.warnings.size(), 1u);
  EXPECT_TRUE(has(sp.warnings[0], "being written by a resolve run")) << sp.warnings[0];
  fs::remove(fx.dir + "/resolve/poses.pending.json");
  // A number beyond double.
  put(fx.dir + "/evaluate.json", "{\"classify\": 1e400}");
  try {
    write_report(o);
    ADD_FAILURE() << "no error";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.file(), fx.dir + "/evaluate.json");
    EXPECT_TRUE(has(e.what(), "malformed JSON")) << e.what();
  }
  fs::remove(fx.dir + "/evaluate.json");
  // --out that is a file.
  put(fx.dir + "/afile", "x");
  o.out = fx.dir + "/afile";
  try {
    write_report(o);
    ADD_FAILURE() << "no error";
  } catch (const IoError& e) {
    EXPECT_TRUE(has(e.what(), "a file of that name exists")) << e.what();
  }
  EXPECT_EQ(slurp(fx.dir + "/afile"), "x");
}

TEST(ReportCli, WritesTheReportAndOneLineErrors) {
  const Fixture fx = make_run("report_cli");
  const test::CmdResult r = test::run_cli("report --run " + fx.dir);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(has(r.out, fx.dir + "/report/index.html")) << r.out;
  EXPECT_TRUE(has(r.out, "2 resolved poses")) << r.out;
  if (bundled_three_dir().empty()) {
    EXPECT_TRUE(has(r.out, "3D viewer unavailable")) << r.out;
  }
  EXPECT_TRUE(fs::is_regular_file(fx.dir + "/report/index.html"));
  const test::CmdResult q = test::run_cli("report --quiet --run " + fx.dir + " --out " + fx.dir + "/r2");
  EXPECT_EQ(q.status, 0) << q.out;
  EXPECT_TRUE(fs::is_regular_file(fx.dir + "/r2/index.html"));
  put(fx.dir + "/bench_detect.json", "{\"samples\": ");
  test::expect_one_line_error("report --run " + fx.dir, "truncated bench_detect.json");
  test::expect_one_line_error("report --run " + fx.dir + "/missing", "no run folder");
}

// An `lcollision active` state file of two rounds (with --test and --calibration).
json active_state(bool with_test) {
  json rounds = json::array();
  for (int r = 0; r < 2; ++r) {
    json round = {{"round", r}, {"labels", 25000}, {"labels_used", 25000 * (r + 1)}, {"colliding_share", 0.5},
                  {"validation_classify", 0.8 + 0.01 * r}, {"seconds", 100.0 + r}, {"total_seconds", 100.0 + 201.0 * r}};
    if (with_test) {
      round["test"] = {{"samples", 20000}, {"classify", r ? 0.8865 : 0.8512}, {"fp_rate", 0.2}, {"fn_rate", 0.08},
                       {"auc", 0.94}, {"defer_share", 0.3}, {"defer_lo", 0.001}, {"defer_hi", 0.999},
                       {"defer_applied", {{"lo", 0.001}, {"hi", 0.999}, {"share", r ? 0.3125 : 0.4}, {"classify", r ? 0.96875 : 0.9655},
                                          {"fn_rate", 0.0175}}}};
      round["calibration"] = {{"samples", 5000}, {"defer_lo", 0.001}, {"defer_hi", 0.999}};
    }
    rounds.push_back(round);
  }
  return {{"format", "lcollision-active-1"}, {"budget", 50000}, {"labels_used", 50000}, {"complete", true},
          {"arguments", {{"strategy", "uncertainty"}, {"candidates", 200000}, {"seed", 1}, {"calibration", 5000}}},
          {"rounds", rounds}};
}

TEST(Report, ActiveLearningSectionPlotsRoundsBesideUniformBaselines) {
  const Fixture fx = make_run("report_active");
  ReportOptions o = options_for(fx);
  {  // no state file, no baseline: no section (and nothing reported missing for it)
    write_report(o);
    const std::string h = slurp(fx.dir + "/report/index.html");
    EXPECT_FALSE(has(h, "id=\"active\""));
  }
  put(fx.dir + "/det.pt.active.json", active_state(true).dump());
  const std::string other = test::fresh_temp_dir("report_active_other");
  put(other + "/second.pt.active.json", active_state(false).dump());
  put(other + "/uniform.json", json{{"classify", 0.8653}, {"fp_rate", 0.216}, {"fn_rate", 0.0967}, {"auc", 0.9366},
                                    {"samples", 20000}, {"defer_applied", {{"share", 0.287}, {"classify", 0.9673}}}}
                                   .dump());
  o.active = {other + "/second.pt.active.json", fx.dir + "/det.pt.active.json"};  // the second one is also in RUN
  o.uniform = {"5e4:" + other + "/uniform.json"};
  const ReportSummary s = write_report(o);
  EXPECT_TRUE(s.missing.empty()) << s.missing[0];
  EXPECT_EQ(std::count(s.found.begin(), s.found.end(), other + "/uniform.json"), 1);
  const std::string h = slurp(fx.dir + "/report/index.html");
  EXPECT_TRUE(has(h, "id=\"active\""));
  EXPECT_TRUE(has(h, "href=\"#active\""));
  int shown_det = 0;
  for (size_t p = h.find("<h3>det.pt</h3>"); p != std::string::npos; p = h.find("<h3>det.pt</h3>", p + 1)) ++shown_det;
  EXPECT_EQ(shown_det, 1);  // named twice, shown once
  EXPECT_TRUE(has(h, "<h3>second.pt</h3>"));
  EXPECT_TRUE(has(h, "88.65%"));   // test CLASSIFY of round 1
  EXPECT_TRUE(has(h, "96.88%"));   // the calibrated cascade's
  EXPECT_TRUE(has(h, "31.2%"));    // its exact share
  EXPECT_TRUE(has(h, "28.7%"));    // the uniform baseline's
  EXPECT_TRUE(has(h, "96.73%"));   // and its cascade
  EXPECT_TRUE(has(h, "86.53%"));   // the uniform baseline
  EXPECT_TRUE(has(h, "50&#8201;000"));
  EXPECT_TRUE(has(h, "5&#8201;000 of them a held-out calibration set"));
  EXPECT_TRUE(has(h, "active learning, 50&#8201;000 labels (det.pt)"));  // key card
  EXPECT_TRUE(has(h, "Test accuracy against exact labels"));
  EXPECT_TRUE(has(h, "class=\"pt\""));
  EXPECT_TRUE(has(h, "det.pt: cascade, calibrated band"));
  EXPECT_TRUE(has(h, "paper (SCAPE, uniform)"));  // 82.8% at 5e4 is inside the label range
  EXPECT_TRUE(has(h, "uniform: network"));

  // Only runs without a test set: said so, no plot.
  ReportOptions q;
  q.run = other;
  write_report(q);
  const std::string hq = slurp(other + "/report/index.html");
  EXPECT_TRUE(has(hq, "id=\"active\""));
  EXPECT_TRUE(has(hq, "were not scored on an independent test set"));
  EXPECT_FALSE(has(hq, "Test accuracy against exact labels"));

  // Bad inputs: typed errors naming the file or the option.
  for (const char* spec : {"50000", "abc:f.json", "0:f.json", "5e4x:f.json", "100:"}) {
    ReportOptions b = o;
    b.uniform = {spec};
    EXPECT_THROW(write_report(b), InvalidArgument) << spec;
  }
  ReportOptions b = o;
  b.uniform = {"100:" + other + "/nope.json"};
  EXPECT_THROW(write_report(b), IoError);
  put(fx.dir + "/det.pt.active.json", json{{"format", "lcollision-model-1"}, {"rounds", json::array()}}.dump());
  try {
    write_report(o);
    ADD_FAILURE() << "no error";
  } catch (const ParseError& e) {
    EXPECT_EQ(e.file(), fx.dir + "/det.pt.active.json");
  }
  put(fx.dir + "/det.pt.active.json", json{{"format", "lcollision-active-1"}, {"rounds", 3}}.dump());
  EXPECT_THROW(write_report(o), ParseError);
  put(fx.dir + "/det.pt.active.json", json{{"format", "lcollision-active-1"}, {"rounds", {{{"labels_used", "many"}}}}}.dump());
  EXPECT_THROW(write_report(o), ParseError);

  // CLI: --active / --uniform, and a one-line error for a bad baseline.
  fs::remove(fx.dir + "/det.pt.active.json");
  const test::CmdResult r = test::run_cli("report --quiet --run " + fx.dir + " --active " + other +
                                          "/second.pt.active.json --uniform 50000:" + other + "/uniform.json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(has(slurp(fx.dir + "/report/index.html"), "<h3>second.pt</h3>"));
  test::expect_one_line_error("report --run " + fx.dir + " --uniform " + other + "/uniform.json", "LABELS:FILE");
}

// ---- headless Chromium -------------------------------------------------------------------

namespace {

std::string find_chromium() {
  if (const char* e = std::getenv("LCOL_CHROMIUM"); e && *e) return e;
  for (const char* c : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"})
    if (fs::exists(c)) return c;
  return "";
}

std::string run_capture(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int st = pclose(p);
  *status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return out;
}

std::string attr(const std::string& dom, const std::string& name) {
  const size_t a = dom.find(name + "=\"");
  if (a == std::string::npos) return "";
  const size_t b = dom.find('"', a + name.size() + 2);
  return dom.substr(a + name.size() + 2, b - a - name.size() - 2);
}

uint32_t be32(const unsigned char* p) { return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3]; }

// Decodes an 8-bit RGB/RGBA non-interlaced PNG; returns false otherwise.
bool decode_png(const std::string& file, int& w, int& h, std::vector<unsigned char>& rgb) {
  const std::string s = slurp(file);
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  if (s.size() < 33 || s.compare(1, 3, "PNG") != 0) return false;
  std::string idat;
  int depth = 0, type = 0, interlace = 0;
  for (size_t at = 8; at + 12 <= s.size();) {
    const uint32_t len = be32(p + at);
    const std::string t = s.substr(at + 4, 4);
    if (at + 12 + len > s.size()) return false;
    if (t == "IHDR") {
      w = int(be32(p + at + 8)), h = int(be32(p + at + 12));
      depth = p[at + 16], type = p[at + 17], interlace = p[at + 20];
    } else if (t == "IDAT") {
      idat.append(s, at + 8, len);
    }
    at += 12 + len;
  }
  if (depth != 8 || (type != 2 && type != 6) || interlace) return false;
  const int bpp = type == 6 ? 4 : 3;
  const size_t stride = size_t(w) * bpp;
  std::vector<unsigned char> raw((stride + 1) * size_t(h));
  uLongf n = raw.size();
  if (uncompress(raw.data(), &n, reinterpret_cast<const Bytef*>(idat.data()), idat.size()) != Z_OK) return false;
  std::vector<unsigned char> img(stride * size_t(h)), prev(stride, 0);
  for (int y = 0; y < h; ++y) {
    const unsigned char f = raw[size_t(y) * (stride + 1)];
    const unsigned char* in = &raw[size_t(y) * (stride + 1) + 1];
    unsigned char* row = &img[size_t(y) * stride];
    for (size_t x = 0; x < stride; ++x) {
      const int a = x >= size_t(bpp) ? row[x - bpp] : 0, b = prev[x], c = x >= size_t(bpp) ? prev[x - bpp] : 0;
      int v = in[x];
      if (f == 1) v += a;
      else if (f == 2) v += b;
      else if (f == 3) v += (a + b) / 2;
      else if (f == 4) {
        const int pp = a + b - c, pa = std::abs(pp - a), pb = std::abs(pp - b), pc = std::abs(pp - c);
        v += (pa <= pb && pa <= pc) ? a : pb <= pc ? b : c;
      }
      row[x] = (unsigned char)v;
    }
    std::copy(row, row + stride, prev.begin());
  }
  rgb.resize(size_t(w) * size_t(h) * 3);
  for (size_t i = 0; i < size_t(w) * size_t(h); ++i)
    for (int k = 0; k < 3; ++k) rgb[3 * i + size_t(k)] = img[i * size_t(bpp) + size_t(k)];
  return true;
}

}  // namespace

// Opens the report from file:// in headless Chromium (WebGL on SwiftShader): the page sets
// data-lcol-status="ok" on <html> once both 3D views drew a non-empty first frame and no
// script error happened; --dump-dom returns the DOM after the scripts ran. Then a
// screenshot, saved in the build folder, decoded and checked for content (not blank).
TEST(ReportBrowser, RendersInHeadlessChromiumWithoutScriptErrors) {
  const std::string chromium = find_chromium();
  if (chromium.empty()) GTEST_SKIP() << "no chromium (apt-get install chromium; or set LCOL_CHROMIUM)";
  if (bundled_three_dir().empty()) GTEST_SKIP() << "three.js was not installed at build time: no 3D viewer to test";
  const Fixture fx = make_run("report_browser");
  const ReportSummary s = write_report(options_for(fx));
  ASSERT_TRUE(s.viewer);
  const std::string url = "file://" + fs::absolute(s.index).string();
  const std::string profile = test::fresh_temp_dir("report_chromium_profile");
  const std::string flags =
      " --headless --no-sandbox --disable-gpu --use-angle=swiftshader --enable-unsafe-swiftshader"
      " --no-first-run --no-default-browser-check --disable-extensions --mute-audio"
      " --user-data-dir=" + profile + " --window-size=1280,900 --virtual-time-budget=20000 ";
  int status = -1;
  const std::string dom = run_capture("timeout 120 " + chromium + flags + "--dump-dom '" + url + "' 2>/dev/null", &status);
  ASSERT_EQ(status, 0) << "chromium --dump-dom failed";
  ASSERT_TRUE(has(dom, "data-lcol-status")) << dom.substr(0, 400);
  EXPECT_EQ(attr(dom, "data-lcol-errors"), "");
  EXPECT_EQ(attr(dom, "data-lcol-status"), "ok") << "errors: " << attr(dom, "data-lcol-errors");
  EXPECT_TRUE(has(dom, "[rendered]"));
  const std::string poses_px = attr(dom, "data-lcol-pixels-poses"), dom_px = attr(dom, "data-lcol-pixels-domains");
  ASSERT_FALSE(poses_px.empty());
  ASSERT_FALSE(dom_px.empty());
  EXPECT_GT(std::stoi(poses_px), 500);  // of ~29000 sampled pixels of a 1180x520 view
  EXPECT_GT(std::stoi(dom_px), 500);

  const std::string shot = std::string(LCOL_TEST_OUT) + "/report_screenshot.png";
  fs::remove(shot);
  run_capture("timeout 120 " + chromium + flags + "--screenshot=" + shot + " '" + url + "' 2>/dev/null", &status);
  ASSERT_EQ(status, 0) << "chromium --screenshot failed";
  int w = 0, h = 0;
  std::vector<unsigned char> rgb;
  ASSERT_TRUE(decode_png(shot, w, h, rgb)) << shot;
  EXPECT_EQ(w, 1280);
  EXPECT_EQ(h, 900);
  // Not blank: many colours, and the viewer area (below the header) holds the body colour
  // (light blue-grey, lit) and the red of the colliding triangles or the page's own inks.
  std::set<int> colours;
  long long bodyish = 0;
  for (size_t i = 0; i < rgb.size(); i += 3) {
    colours.insert((rgb[i] >> 3) << 10 | (rgb[i + 1] >> 3) << 5 | (rgb[i + 2] >> 3));
    const int r = rgb[i], g = rgb[i + 1], b = rgb[i + 2];
    if (b > r + 8 && b >= g && b > 90 && b < 235 && r > 60) ++bodyish;
  }
  EXPECT_GT(colours.size(), 200u);
  EXPECT_GT(bodyish, 2000);
  std::printf("screenshot: %s (%zu colours)\n", shot.c_str(), colours.size());

  // A data.js of another build (a report of the renamed run, copied in: what a report run
  // stopped between its two writes leaves) is refused with an error, not shown.
  put(fx.dir + "/run.json", json{{"name", "another build"}}.dump());
  ReportOptions other = options_for(fx);
  other.out = fx.dir + "/report_other";
  write_report(other);
  fs::copy_file(other.out + "/data.js", fs::path(s.index).parent_path() / "data.js", fs::copy_options::overwrite_existing);
  const std::string dom2 = run_capture("timeout 120 " + chromium + flags + "--dump-dom '" + url + "' 2>/dev/null", &status);
  ASSERT_EQ(status, 0) << "chromium --dump-dom failed";
  EXPECT_EQ(attr(dom2, "data-lcol-status"), "error");
  EXPECT_TRUE(has(attr(dom2, "data-lcol-errors"), "another build")) << attr(dom2, "data-lcol-errors");
}
