// `lcollision check MESH|FOLDER... [--json] [--colour OUT] [--adjacent]`: exact
// self-collision of each mesh. Meshes of one topology share one detector (built once, refitted
// per pose); a folder is a family checked in parallel with a progress line.
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_checks.h"
#include "cli_io.h"
#include "collision/self_collision.h"
#include "commands.h"
#include "mesh/errors.h"
#include "mesh/family.h"
#include "mesh/io.h"
#include "progress.h"

namespace fs = std::filesystem;

namespace lcol::cli {
namespace {

struct CheckOptions {
  std::vector<std::string> inputs;
  bool json = false;
  bool adjacent = false;
  std::string colour;
  int threads = 0;
};

struct Checked {
  std::string file;
  CollisionResult result;
  double ms = 0;        // refit + traversal + exact tests + depths + energy
  double build_ms = 0;  // detector construction, shared by the poses of one topology
};

// One group of poses of one topology.
struct Group {
  Faces F;
  std::vector<Vertices> poses;
  std::vector<std::string> files;
  std::string label;  // folder name or file name, for the progress line
};

std::vector<Group> load_inputs(const std::vector<std::string>& inputs) {
  std::vector<Group> groups;
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (!fs::exists(in, ec)) throw IoError(in, "no such file or folder");
    MeshFamily fam = load_family(in);
    if (!groups.empty() && !fs::is_directory(in) && groups.back().F.rows() == fam.F.rows() &&
        groups.back().F == fam.F && groups.back().poses[0].rows() == fam.poses[0].rows()) {
      groups.back().poses.push_back(std::move(fam.poses[0]));
      groups.back().files.push_back(fam.files[0]);
      continue;
    }
    groups.push_back(Group{std::move(fam.F), std::move(fam.poses), std::move(fam.files),
                           fs::path(in).filename().string()});
  }
  return groups;
}

std::vector<Checked> check_group(const Group& g, const CollisionRequest& req) {
  const auto t0 = std::chrono::steady_clock::now();
  SelfCollisionDetector det(g.F, g.poses[0]);
  const double build_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::vector<Checked> out(g.poses.size());
  Progress progress("checking " + g.label, (long long)g.poses.size(), "poses");
  ProgressTicker ticker(progress);
  tbb::parallel_for(size_t(0), g.poses.size(), [&](size_t i) {
    const auto a = std::chrono::steady_clock::now();
    out[i].result = det.detect(g.poses[i], req);
    out[i].ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count();
    out[i].file = g.files[i];
    out[i].build_ms = build_ms;
    progress.add();
  });
  return out;
}

void write_colour(const std::string& path, const Vertices& V, const Faces& F,
                  const CollisionResult& r) {
  std::vector<std::array<unsigned char, 3>> colours(F.rows(), {200, 200, 200});
  for (auto [a, b] : r.adjacent_pairs) colours[a] = colours[b] = {255, 160, 0};
  for (auto [a, b] : r.pairs) colours[a] = colours[b] = {230, 20, 20};
  write_ply(path, V, F, colours);
}

void run_check(const CheckOptions& o) {
  std::unique_ptr<tbb::global_control> limit;
  if (o.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  o.threads);
  const std::vector<Group> groups = load_inputs(o.inputs);
  size_t total = 0;
  for (const auto& g : groups) total += g.poses.size();
  std::vector<std::string> colour_files;  // per pose, in the order of the groups
  if (!o.colour.empty() && total > 1) {
    std::vector<std::string> files;
    for (const auto& g : groups) files.insert(files.end(), g.files.begin(), g.files.end());
    for (const std::string& n : file_labels(files, ".ply", "--colour", "check them in separate runs"))
      colour_files.push_back((fs::path(o.colour) / n).string());
    make_output_folder(o.colour, "--colour");
  } else if (!o.colour.empty()) {
    require_ply_name(o.colour, "--colour");  // one mesh: a file
  }
  CollisionRequest req;
  req.adjacent = o.adjacent;
  size_t pose = 0;
  for (const auto& g : groups) {
    const std::vector<Checked> results = check_group(g, req);
    for (size_t i = 0; i < results.size(); ++i) {
      const Checked& c = results[i];
      const CollisionResult& r = c.result;
      if (o.json) {
        nlohmann::ordered_json j = {{"file", c.file},
                            {"vertices", g.poses[i].rows()},
                            {"faces", g.F.rows()},
                            {"colliding", r.colliding()},
                            {"pairs", r.pairs.size()},
                            {"energy", r.energy},
                            {"ms", c.ms},
                            {"build_ms", c.build_ms}};
        if (o.adjacent) j["adjacent_pairs"] = r.adjacent_pairs.size();
        std::printf("%s\n", json_text(j).c_str());
      } else {
        std::printf("%s: %s, %zu pairs, energy %.6g, %.3f ms", c.file.c_str(),
                    r.colliding() ? "self-colliding" : "collision-free", r.pairs.size(), r.energy,
                    c.ms);
        if (o.adjacent) std::printf(", %zu adjacent fold-over pairs", r.adjacent_pairs.size());
        std::printf("\n");
      }
      if (!o.colour.empty())
        write_colour(total == 1 ? o.colour : colour_files[pose], g.poses[i], g.F, r);
      ++pose;
    }
  }
}

}  // namespace

void register_check(CLI::App& app) {
  auto opt = std::make_shared<CheckOptions>();
  CLI::App* cmd = app.add_subcommand(
      "check",
      "Exact self-collision of meshes: pairs of triangles sharing no vertex that intersect, "
      "their penetration depth and the energy sum of PD^2 (units of the mesh squared). A folder "
      "is a family of one topology, checked in parallel.");
  cmd->add_option("meshes", opt->inputs, "mesh files (.obj, .ply, .off) or folders of them")
      ->required();
  cmd->add_flag("--json", opt->json,
                "one JSON object per mesh: file, vertices, faces, colliding, pairs, energy, ms "
                "(per-pose detection cost, parsing excluded), build_ms");
  cmd->add_option("--colour,--color", opt->colour,
                  "write the mesh as PLY with colliding triangles red (one mesh: a .ply file; a folder when checking "
                  "several meshes: one STEM.ply per input; inputs sharing a stem get NAME.ply "
                  "(x.obj.ply, x.off.ply), then PARENT_NAME.ply (a_x.obj.ply) if names still "
                  "clash; never overwrites one output with another)");
  cmd->add_flag("--adjacent", opt->adjacent,
                "also count pairs sharing a vertex or an edge that intersect elsewhere "
                "(fold-overs), reported apart and without depth");
  cmd->add_option("--threads", opt->threads, "worker threads (default: all cores)")
      ->check(non_negative_integer());
  cmd->callback([opt] { run_check(*opt); });
}

}  // namespace lcol::cli
