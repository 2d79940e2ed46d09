// `lcollision body ...`: the built-in rigged MakeHuman body.
//   body sample --count N --seed S [--vertices 2500|full] --out DIR [--check] [--threads T]
//   body rest [--vertices 2500|full] --out FILE
//   body limits [--json]
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "body/body.h"
#include "cli_checks.h"
#include "mesh/atomic_file.h"
#include "mesh/output_lock.h"
#include "mesh/json_file.h"
#include "cli_io.h"
#include "collision/self_collision.h"
#include "commands.h"
#include "mesh/errors.h"
#include "mesh/io.h"
#include "progress.h"

namespace fs = std::filesystem;

namespace lcol::cli {
namespace {

constexpr double kPi = 3.14159265358979323846;

// "full" -> 0 (full resolution); a number of vertices otherwise.
int parse_vertices(const std::string& s) {
  if (s == "full") return 0;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno != 0 || v < 4 || v > 100000000)
    throw InvalidArgument("--vertices: expected 'full' or a vertex count >= 4, found '" + s + "'");
  return int(v);
}

Body load_body(const std::string& vertices) {
  BodyOptions o;
  o.vertices = parse_vertices(vertices);
  Body body = Body::load(o);
  // A target above the full mesh's count would quietly give the full mesh under another name
  // (a folder of "--vertices 20000" refuses a rerun with "--vertices full" of the same files).
  if (o.vertices > body.num_vertices())
    throw InvalidArgument("--vertices: the body has " + std::to_string(body.num_vertices()) +
                          " vertices in full; give at most that or 'full', found '" + vertices + "'");
  return body;
}

std::string pose_file(const fs::path& dir, long long i) {
  char name[64];
  std::snprintf(name, sizeof name, "pose_%05lld.obj", i);
  return (dir / name).string();
}


// ---------------------------------------------------------------------------------------
struct SampleOptions {
  long long count = 0;
  std::uint64_t seed = 0;
  std::string vertices = "2500";
  std::string out;
  bool check = false;
  int threads = 0;
};

void run_sample(const SampleOptions& o) {
  std::unique_ptr<tbb::global_control> limit;
  if (o.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  o.threads);
  const int want_vertices = parse_vertices(o.vertices);
  const fs::path dir(o.out);
  const Body body = load_body(o.vertices);  // bad --vertices: refused before the folder is made
  make_output_folder(o.out, "--out");
  const OutputLock out_lock(o.out);  // another run into the folder is refused (counts would race)

  // The folder's manifest: one seed and resolution per folder.
  nlohmann::ordered_json manifest = {{"generator", "lcollision body sample"},
                                     {"format", 1},
                                     {"seed", o.seed},
                                     {"vertices", want_vertices == 0 ? nlohmann::ordered_json("full")
                                                                     : nlohmann::ordered_json(want_vertices)},
                                     {"mesh_vertices", body.num_vertices()},
                                     {"mesh_faces", body.faces().rows()},
                                     {"files", "pose_%05d.obj"},
                                     {"count", o.count}};
  const fs::path mpath = dir / "body_sample.json";
  if (fs::exists(mpath)) {
    const nlohmann::json old = read_json_file(mpath.string());
    for (const char* key : {"seed", "vertices", "mesh_vertices", "mesh_faces"})
      if (!old.contains(key) || old[key].dump() != manifest[key].dump())
        throw InvalidArgument(o.out + " holds poses of another run (" + key + " " +
                              (old.contains(key) ? old[key].dump() : "missing") + ", this run " +
                              manifest[key].dump() + "); use another --out");
  } else {
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string n = e.path().filename().string();
      if (n.rfind("pose_", 0) == 0 && e.path().extension() == ".obj")
        throw InvalidArgument(o.out + " holds pose files but no body_sample.json; use another --out");
    }
  }
  // The folder holds exactly this run's poses: those of an earlier run with a larger --count
  // (the same seed and resolution, so the same files) are removed, so that the folder read as
  // a family has --count poses. Other files are left alone.
  long long removed = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.size() < 14 || n.rfind("pose_", 0) != 0 || e.path().extension() != ".obj") continue;
    const std::string digits = n.substr(5, n.size() - 9);
    if (digits.size() > 18 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const long long index = std::stoll(digits);
    if (index >= o.count && pose_file(dir, index) == e.path().string()) {
      fs::remove(e.path());
      ++removed;
    }
  }
  write_file_atomic(mpath.string(), manifest.dump(2) + "\n");

  const PoseSampler sampler = body.sampler(o.seed);
  std::unique_ptr<SelfCollisionDetector> det;
  if (o.check) det = std::make_unique<SelfCollisionDetector>(body.faces(), body.rest());
  std::atomic<long long> written{0}, skipped{0}, colliding{0}, rewritten{0};
  Progress progress("sampling", o.count, "poses");
  auto work = [&] {
    tbb::parallel_for(0LL, o.count, [&](long long i) {
      const std::string path = pose_file(dir, i);
      bool exists = fs::exists(path);
      if (!exists || det) {
        const Vertices V = body.skin(sampler.sample(std::uint64_t(i)).pose);
        if (exists && det) {
          // With --check the pose is made anyway: a kept file that is not it (damaged or edited
          // since; OBJ keeps doubles exactly) is written again, so --check speaks of the files.
          bool same = false;
          try {
            const TriMesh m = read_obj(path);
            same = m.F == body.faces() && m.V == V;
          } catch (const Error&) {
          }
          if (!same) {
            exists = false;
            ++rewritten;
          }
        }
        if (!exists) {
          write_obj(path, V, body.faces());
          ++written;
        }
        if (det && det->collides(V)) ++colliding;
      }
      if (exists) ++skipped;
      progress.add();
    });
  };
  // With a single thread the progress loop below would starve the work: run it inline.
  const bool one_thread =
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism) <= 1 ||
      tbb::this_task_arena::max_concurrency() <= 1;
  if (o.count < 8 || one_thread) {
    work();
  } else {
    tbb::task_group tg;
    tg.run(work);
    while (progress.done() < o.count) {
      progress.draw();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    tg.wait();
    progress.finish();
  }
  std::printf("%s: %lld poses (%lld written, %lld already there", o.out.c_str(), o.count, written.load(),
              skipped.load());
  if (removed) std::printf(", %lld beyond --count removed", removed);
  if (rewritten) std::printf(", %lld of them damaged or changed and written again", rewritten.load());
  std::printf("), %d vertices, %ld faces, seed %llu\n", body.num_vertices(), long(body.faces().rows()),
              (unsigned long long)o.seed);
  if (det)
    std::printf("self-colliding: %lld of %lld (%.1f%%)\n", colliding.load(), o.count,
                o.count > 0 ? 100.0 * double(colliding.load()) / double(o.count) : 0.0);
}

// ---------------------------------------------------------------------------------------
struct RestOptions {
  std::string vertices = "2500";
  std::string out;
};

void run_rest(const RestOptions& o) {
  const Body body = load_body(o.vertices);
  write_mesh(o.out, body.rest(), body.faces());
  std::printf("%s: rest pose, %d vertices, %ld faces", o.out.c_str(), body.num_vertices(),
              long(body.faces().rows()));
  if (body.decimated())
    std::printf(", decimated in %.3f s, %s", body.decimation().seconds,
                body.decimation().closed() ? "closed" : "with boundary");
  std::printf("\n");
}

// ---------------------------------------------------------------------------------------
void run_limits(bool json) {
  const Body body = Body::load();
  const Skeleton& s = body.skeleton();
  const JointLimits& L = body.limits();
  nlohmann::ordered_json all = nlohmann::ordered_json::array();
  // Degrees rounded to 1e-9 (the limits are whole or tenth degrees stored in radians: the
  // conversion back printed 119.99999999999999).
  auto deg = [](double rad) { return std::round(rad * 180 / kPi * 1e9) / 1e9; };
  for (int b : L.movable()) {
    const JointLimit& l = L.bones[size_t(b)];
    if (json) {
      nlohmann::ordered_json j = {{"bone", s.bone(b).name}};
      for (int k = 0; k < 3; ++k)
        j[std::string(1, "xyz"[k])] = {deg(l.axis[size_t(k)].lo), deg(l.axis[size_t(k)].hi)};
      all.push_back(j);
    } else {
      std::printf("%-14s", s.bone(b).name.c_str());
      for (int k = 0; k < 3; ++k)
        std::printf("  %c [%7.1f, %6.1f]", "xyz"[k], deg(l.axis[size_t(k)].lo), deg(l.axis[size_t(k)].hi));
      std::printf("\n");
    }
  }
  if (json) std::printf("%s\n", all.dump().c_str());
}

}  // namespace

void register_body(CLI::App& app) {
  CLI::App* body = app.add_subcommand(
      "body",
      "The built-in rigged MakeHuman body (CC0): random poses within joint limits, rest mesh, "
      "joint limits. Assets are read from $LCOL_ASSETS (default: the source tree's assets/).");
  body->require_subcommand(1);

  auto so = std::make_shared<SampleOptions>();
  CLI::App* sample = body->add_subcommand(
      "sample",
      "Write N random poses of one topology as DIR/pose_00000.obj ... (linear blend skinning "
      "of poses from the joint-limit sampler, a mix of free poses and collision-prone "
      "templates). Pose i depends only on (--seed, i, --vertices). Resumable: an existing "
      "pose file is kept and not rewritten (files are written atomically, so an existing "
      "file is complete and identical to what this run would write); DIR/body_sample.json "
      "records seed and resolution, and a rerun with another seed or resolution in the same "
      "DIR is refused. A rerun with a larger --count adds the missing poses; one with a smaller "
      "--count removes the poses beyond it.");
  sample->add_option("--count", so->count, "number of poses")
      ->required()
      ->check(non_negative_integer(LLONG_MAX));
  sample->add_option("--seed", so->seed, "random seed (any unsigned 64-bit integer)")->required()->check(cli::seed_value());
  sample->add_option("--vertices", so->vertices,
                     "'full' (13380 vertices) or a decimation target (default 2500)");
  sample->add_option("--out", so->out, "output folder")->required();
  sample->add_flag("--check", so->check,
                   "also run the exact self-collision detector on every pose and print the "
                   "share that self-collides (a kept pose file that is not the pose, damaged "
                   "or edited, is written again)");
  sample->add_option("--threads", so->threads, "worker threads (default: all cores)")
      ->check(non_negative_integer());
  sample->callback([so] { run_sample(*so); });

  auto ro = std::make_shared<RestOptions>();
  CLI::App* rest = body->add_subcommand("rest", "Write the rest pose (OBJ, PLY or OFF by extension).");
  rest->add_option("--vertices", ro->vertices,
                   "'full' (13380 vertices) or a decimation target (default 2500)");
  rest->add_option("--out", ro->out, "output mesh file")->required();
  rest->callback([ro] { run_rest(*ro); });

  auto json = std::make_shared<bool>(false);
  CLI::App* limits = body->add_subcommand(
      "limits",
      "Print the joint limits the sampler uses: per movable bone, the Euler angles x, y, z "
      "(R = Rz Rx Ry in the bone's rest frame) in degrees, from the anatomical table widened "
      "by the shipped BVH motions.");
  limits->add_flag("--json", *json, "one JSON array");
  limits->callback([json] { run_limits(*json); });
}

}  // namespace lcol::cli
