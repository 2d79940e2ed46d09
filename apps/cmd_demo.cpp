// `lcollision demo [--out DIR] [--quick]`: the whole pipeline on the built-in MakeHuman body
// at the decimated resolution, each stage a command of this tool run as a child process:
//   1 poses      body sample --count P --vertices 2500         -> DIR/poses/
//   2 stage 1    train-embedding (ACAP features, bilevel AE)   -> DIR/model/, DIR/embedding.json
//   3 domains    domains                                       -> DIR/domains.ply
//   4 augment    augment --samples M                           -> DIR/samples.h5
//   5 stage 2    train-detector                                -> DIR/detector.pt, DIR/train_detector.json
//   6 evaluate   evaluate --json (validation split)            -> DIR/evaluate.json
//   7 timing     bench-detect                                  -> DIR/bench_detect.json
//   8 response   resolve --random R (certified)                -> DIR/resolve/
//   9 report     report --run DIR                              -> DIR/report/index.html
// then DIR/run.json (stage times, key figures) and a summary on the terminal. With
// `--family FAMILY_DIR` the same stages run on the user's own family instead (stage 1 on its
// meshes; no step 1), in its units (--unit-mm, default 1000: metres). Every stage writes its
// outputs atomically and the stages resume (poses, checkpoints, augment blocks); a finished
// stage is skipped on a rerun, so an interrupted demo continues where it stopped, unless a
// stage it reads from ran again (then it runs again too); stage 1 also runs again when the
// meshes it was trained on (the family's, or the body's poses) changed since (their mark,
// family_files_hash, in embedding.json).
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "cli_checks.h"
#include "cli_io.h"
#include "cli_main.h"
#include "commands.h"
#include "mesh/atomic_file.h"
#include "mesh/json_file.h"
#include "mesh/output_lock.h"
#include "mesh/errors.h"
#include "mesh/family.h"

namespace fs = std::filesystem;

namespace lcol::cli {
namespace {

struct DemoCli {
  std::string out = "out/demo";
  // A family of the user's (a folder of meshes of one topology) instead of the built-in body.
  std::string family;
  double unit_mm = 0;  // millimetres per mesh unit; 0: 100 for the built-in body, 1000 for a family
  int z0 = 10;         // stage 1's |Z0| (domains)
  bool quick = false;
  unsigned long long seed = 1;
  int poses = 0;        // 0: 150 (quick: 48)
  long long samples = 0;  // 0: 20000 (quick: 3000)
  int resolve = 0;      // 0: 100 (quick: 10)
  // SiLU: smooth for the response's SQP solver and it trains at these settings (softplus
  // stalled at the majority class on the body's samples and on SCAPE at lr 3e-3).
  std::string activation = "silu";
  // R > 0: label the samples' contact types with R regions and train the detector with the
  // contact head (augment --contacts R, train-detector --contact-weight 0.65); 0: the
  // paper's classifier.
  int contact_regions = 32;
};


// Runs `lcollision args...` as a child (stderr, with its progress line, goes to ours). With
// `stdout_to` non-empty its standard output is written there atomically (PATH.tmp, rename)
// when it succeeds. Throws Error naming the stage when it fails.
void run_stage(const std::string& stage, std::vector<std::string> args, const std::string& stdout_to = "") {
  const std::string exe = executable_beside("lcollision");
  std::fflush(stdout);
  const std::string tmp = stdout_to.empty() ? "" : stdout_to + ".tmp";
  const pid_t pid = fork();
  if (pid < 0) throw Error("demo: cannot start " + stage);
  if (pid == 0) {
    if (!tmp.empty()) {
      FILE* f = std::freopen(tmp.c_str(), "w", stdout);
      if (!f) _exit(127);
    } else {
      // The children's own summaries would clutter the demo's terminal: keep them in DIR.
      if (!std::freopen("/dev/null", "w", stdout)) _exit(127);
    }
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(exe.c_str()));
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(exe.c_str(), argv.data());
    _exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw Error("demo: lost the " + stage + " process");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::error_code ec;
    if (!tmp.empty()) fs::remove(tmp, ec);
    throw Error("demo: stage '" + stage + "' failed (" +
                (WIFSIGNALED(status) ? "signal " + std::to_string(WTERMSIG(status))
                                     : "exit " + std::to_string(WEXITSTATUS(status))) +
                (WIFEXITED(status) && WEXITSTATUS(status) == 1 ? ": the error above); fix that and rerun"
                                                                : "); rerun") +
                " the same command to resume");
  }
  if (!tmp.empty()) {
    std::error_code ec;
    fs::rename(tmp, stdout_to, ec);
    if (ec) throw IoError(stdout_to, "cannot rename " + tmp + ": " + ec.message());
  }
}

nlohmann::json read_json(const fs::path& p) {
  try {
    return read_json_file(p.string());
  } catch (const Error&) {  // missing, unreadable, not a regular file or not JSON
    return nullptr;
  }
}

void write_json_atomic(const fs::path& p, const nlohmann::ordered_json& j) {
  write_file_atomic(p.string(), json_text(j, 1) + "\n");
}

double num(const nlohmann::json& j, const char* a, const char* b = nullptr) {
  if (!j.is_object() || !j.contains(a)) return NAN;
  const nlohmann::json& x = b ? j[a] : j;
  const char* k = b ? b : a;
  if (!x.is_object() || !x.contains(k) || !x[k].is_number()) return NAN;
  return x[k].get<double>();
}

// The poses stage 1 trained on and held out (embedding.json's report), NaN without one.
double stage1_poses(const nlohmann::json& embedding) {
  return num(embedding, "train", "poses") + num(embedding, "heldout", "poses");
}

void run_demo(const DemoCli& c) {
  const bool q = c.quick;
  const int P = c.poses > 0 ? c.poses : (q ? 48 : 150);
  const long long M = c.samples > 0 ? c.samples : (q ? 3000 : 20000);
  const int R = c.resolve > 0 ? c.resolve : (q ? 10 : 100);
  const std::string seed = std::to_string(c.seed);
  const fs::path dir(c.out);
  std::error_code ec;
  const bool own = !c.family.empty();
  std::string family;  // absolute, so that the settings name one folder wherever the run starts
  size_t family_meshes = 0;
  std::string family_hash;  // of its files now (family_files_hash), against stage 1's record
  std::vector<std::string> family_files;
  if (own) {
    if (c.poses > 0)
      throw InvalidArgument("demo: --poses samples the built-in body; a --family run trains on the family's meshes");
    if (!fs::is_directory(c.family, ec))
      throw IoError(c.family, fs::exists(c.family, ec) ? "is a file; --family takes a folder of meshes of one topology"
                                                       : "no such folder (--family: a folder of meshes of one topology)");
    // The folder as the system finds it (symbolic links resolved: "link/../fam" is the folder
    // beside the link's target, not beside the link), so that the files listed and hashed
    // here are the ones stage 1 reads.
    fs::path f = fs::weakly_canonical(fs::absolute(c.family), ec);
    if (ec) f = fs::absolute(c.family).lexically_normal(), ec.clear();
    if (f.filename().empty()) f = f.parent_path();  // "scape/": the folder, without the separator
    family = f.string();
    family_files = list_mesh_files(family);  // Error when it holds none
    family_meshes = family_files.size();
    if (family_meshes < 2)
      throw InvalidArgument("demo: " + c.family + " holds 1 mesh; stage 1 needs at least 2 poses of the family");
    family_hash = family_files_hash(family_files);
    // The demo writes meshes into --out and its folders (domains.ply, model/reference.obj,
    // resolve/*.obj): a family there would take them for poses on the next run.
    const fs::path fam_real = fs::weakly_canonical(f, ec), out_real = fs::weakly_canonical(fs::absolute(c.out), ec);
    const auto [o_end, f_at] = std::mismatch(out_real.begin(), out_real.end(), fam_real.begin(), fam_real.end());
    if (o_end == out_real.end())
      throw InvalidArgument("demo: --family " + c.family + " is " + (f_at == fam_real.end() ? "the" : "inside the") +
                            " --out folder " + c.out + ", where the demo writes its meshes; keep the family outside it");
  }
  const double unit_mm = c.unit_mm > 0 ? c.unit_mm : own ? 1000 : 100;
  char unit_text[32];
  std::snprintf(unit_text, sizeof unit_text, "%.17g", unit_mm);
  make_output_folder(c.out, "--out");
  const OutputLock out_lock(c.out);  // a second demo into the folder is refused (its stages would race)
  auto path = [&](const char* name) { return (dir / name).string(); };
  // The settings are part of the run: a rerun with other ones in the same folder is refused
  // (the stages would resume with mixed settings otherwise).
  nlohmann::ordered_json settings = {{"quick", q},         {"seed", c.seed},
                                     {"poses", own ? 0 : P}, {"samples", M},
                                     {"resolve", R},       {"activation", c.activation},
                                     {"contact_regions", c.contact_regions}};
  // Written only where they differ from the built-in run's, so that earlier demo folders
  // (whose settings lack them) still resume.
  if (own) settings["family"] = family;
  if (own || unit_mm != 100) settings["unit_mm"] = unit_mm;
  if (c.z0 != 10) settings["z0"] = c.z0;
  const fs::path settings_path = dir / "demo_settings.json";
  if (fs::exists(settings_path, ec)) {
    const nlohmann::json old = read_json(settings_path);
    if (old != nlohmann::json(settings)) {
      // Name what differs: "family: /a there, /b here; samples: 3000 there, 1000 here".
      std::string diff;
      const nlohmann::json now(settings), before = old.is_object() ? old : nlohmann::json::object();
      std::set<std::string> keys;
      for (const auto& [k, v] : now.items()) keys.insert(k);
      for (const auto& [k, v] : before.items()) keys.insert(k);
      // Keys written only where they differ from the built-in run's stand for its defaults.
      const nlohmann::json defaults = {{"family", "(the built-in body)"}, {"unit_mm", 100}, {"z0", 10}};
      auto value = [&](const nlohmann::json& j, const std::string& k) {
        return j.contains(k) ? j[k] : defaults.contains(k) ? defaults[k] : nlohmann::json("(unset)");
      };
      for (const std::string& k : keys) {
        const nlohmann::json a = value(before, k), b = value(now, k);
        if (a != b) diff += (diff.empty() ? "" : "; ") + k + ": " + json_text(a) + " there, " + json_text(b) + " here";
      }
      throw InvalidArgument(c.out + " holds a demo run with other settings (" + (diff.empty() ? old.dump() : diff) +
                            "); use another --out or remove it");
    }
  } else {
    write_json_atomic(settings_path, settings);
  }

  struct Stage {
    std::string name, what;
    std::vector<std::string> args;
    std::string stdout_to, done_file;
    // Files later stages read (relative to the run folder): a stage whose record exists but
    // one of these is gone (a deleted detector.pt) runs again instead of being kept.
    std::vector<std::string> outputs = {};
    // The stages whose outputs it reads: when one of them runs again, so does this one (a
    // retrained stage 1 left the kept detector of the old model beside it) ...
    std::vector<std::string> after = {};
    // ... from scratch: its `outputs` and these other files of its earlier run are removed
    // first (a resumable stage would refuse or resume them: augment's samples of the old model).
    std::vector<std::string> stale = {};
  };
  const std::string e1 = q ? "60" : "200", e2 = q ? "100" : "400";
  // Stage 1's line; with a family, "on the [COUNT ]meshes of FAMILY".
  auto stage1_what = [&](const std::string& count) {
    return "ACAP features and the bilevel autoencoder (stage 1" +
           (own ? ", on the " + count + "meshes of " + c.family : std::string()) + ")";
  };
  // Stage 2: the paper's 30 epochs at batch 256 (lr 3e-3) by default; the quick run has few
  // samples, so smaller batches and more epochs to get enough steps.
  const std::string epochs = q ? "15" : "30", batch = q ? "64" : "256", lr = q ? "1e-3" : "3e-3";
  std::vector<std::string> contacts, contact_head;
  if (c.contact_regions > 0) {
    contacts = {"--contacts", std::to_string(c.contact_regions)};
    contact_head = {"--contact-weight", "0.65"};
  }
  auto with = [](std::vector<std::string> a, const std::vector<std::string>& more) {
    a.insert(a.end(), more.begin(), more.end());
    return a;
  };
  // Threads: stage 1's products are small, and one thread is faster than two even on idle
  // cores (27 s vs 31 s for the quick stage 1); stage 2 gets two (OpenMP, passive waiting: see
  // set_torch_threads in src/nn/torch_util.h).
  std::vector<Stage> stages = {
      {"poses", "sample " + std::to_string(P) + " poses of the built-in body (2500 vertices)",
       // --check: a kept pose file that is not its pose (edited, damaged) is written again
       {"body", "sample", "--count", std::to_string(P), "--seed", seed, "--vertices", "2500",
        "--out", path("poses"), "--check"},
       "", "", {"poses/body_sample.json"}},
      {"stage1", stage1_what(own ? std::to_string(family_meshes) + " " : ""),
       {"train-embedding", "--family", own ? family : path("poses"), "--out", path("model"), "--z0",
        std::to_string(c.z0), "--z2", "4", "--epochs1", e1, "--epochs2", e2, "--seed", seed,
        "--holdout-every", "10", "--unit-mm", unit_text, "--threads", "1", "--json",
        // a checkpoint of an interrupted stage 1 on the family as it was is the demo's own
        "--restart-on-mismatch"},
       path("embedding.json"), path("embedding.json"),
       {"model/model.json", "model/embedding.pt", "model/scaling.bin", "model/reference.obj"}, {"poses"}},
      {"domains", "the soft domain decomposition (paper Figure 2)",
       {"domains", "--model", path("model"), "--out", path("domains.ply")},
       "", path("domains.ply"), {}, {"stage1"}},
      {"augment", "label " + std::to_string(M) + " latent samples exactly",
       with({"augment", "--model", path("model"), "--samples", std::to_string(M), "--seed", seed,
             "--out", path("samples.h5"), "--json"}, contacts),
       path("augment.json"), path("augment.json"), {"samples.h5"}, {"stage1"}},
      {"stage2", "train the collision detector (stage 2, " + c.activation +
                     (c.contact_regions > 0 ? ", contact head on " + std::to_string(c.contact_regions) + " regions" : std::string()) + ")",
       with({"train-detector", "--model", path("model"), "--data", path("samples.h5"), "--out",
             path("detector.pt"), "--variant", "ours", "--activation", c.activation, "--epochs",
             epochs, "--batch", batch, "--lr", lr, "--seed", seed, "--threads", "2", "--json"},
            contact_head),
       path("train_detector.json"), path("train_detector.json"), {"detector.pt"}, {"augment"},
       {"detector.pt.checkpoint"}},
      {"evaluate", "evaluate on the validation split",
       {"evaluate", "--model", path("model"), "--detector", path("detector.pt"), "--data",
        path("samples.h5"), "--json"},
       path("evaluate.json"), path("evaluate.json"), {}, {"stage2"}},
      {"timing", "time the learned detector against FCL and the exact detector",
       {"bench-detect", "--model", path("model"), "--detector", path("detector.pt"),
        "--samples", q ? "1000" : "5000", "--fcl-samples", q ? "20" : "100", "--seed",
        std::to_string(c.seed + 1000), "--json"},
       path("bench_detect.json"), path("bench_detect.json"), {}, {"stage2"}},
      {"response", "resolve " + std::to_string(R) + " colliding poses, certified exactly",
       {"resolve", "--unit-mm", unit_text /* the built-in body is in decimetres */, "--model", path("model"),
        "--detector", path("detector.pt"), "--random",
        std::to_string(R), "--seed", std::to_string(c.seed + 2000), "--out", path("resolve"),
        "--json"},
       path("resolve.json"), path("resolve.json"), {"resolve/summary.json"}, {"stage2"}},
  };
  if (own) stages.erase(stages.begin());  // the family's meshes are the poses
  // The report's title: "demo", or "demo on FAMILY" (the folder's name).
  const std::string run_name = own ? "demo on " + fs::path(family).filename().string() : "demo";
  // The report comes last, after run.json holds the summary it shows.
  const size_t nstages = stages.size() + 1;
  nlohmann::ordered_json times = nlohmann::ordered_json::object();
  const nlohmann::json old_run = read_json(dir / "run.json");
  const auto t_all = std::chrono::steady_clock::now();
  // Stages whose records were removed because a stage they read from runs again, with that
  // stage's name.
  std::map<std::string, std::string> invalidated;
  for (size_t i = 0; i < stages.size(); ++i) {
    const Stage& s = stages[i];
    // Done: its record exists and so do the files later stages read.
    bool done = !s.done_file.empty() && fs::exists(s.done_file, ec);
    std::string missing;
    for (const std::string& f : s.outputs)
      if (done && !fs::exists(dir / f, ec)) missing = f, done = false;
    // Stage 1 is kept only for the files it was trained on (the family's, or the body's poses
    // as the poses stage left them): its record names their mark. A record written before the
    // mark has none: kept, with a warning for a family that now holds another number of meshes.
    bool family_changed = false;
    std::string count_warning;
    const std::string meshes_of = own ? c.family : path("poses");
    if (done && s.name == "stage1") {
      const nlohmann::json em = read_json(dir / "embedding.json");
      if (em.is_object() && em.contains("family_hash")) {
        if (em["family_hash"] != (own ? family_hash : family_files_hash(list_mesh_files(path("poses")))))
          family_changed = true, done = false;
      } else if (own) {
        const double trained = stage1_poses(em);
        if (std::isfinite(trained) && size_t(trained) != family_meshes) {
          char buf[64];
          std::snprintf(buf, sizeof buf, "%zu meshes; stage 1 was trained on the %.0f", family_meshes, trained);
          count_warning = "demo: warning: " + c.family + " now holds " + buf + " it held then (kept; remove " +
                          path("model") + " to train it again on the family as it is)";
        }
      }
    }
    const auto inv = invalidated.find(s.name);
    const std::string note = done ? " (done, kept)"
                             : !missing.empty() ? " (" + missing + " is missing: again)"
                             : family_changed ? " (again: the meshes of " + meshes_of + " changed since it was trained)"
                             : inv != invalidated.end() ? " (again: '" + inv->second + "' ran again)"
                                                        : "";
    // A kept stage 1 of a family: the count of the family now may not be what it was trained
    // on (the warning says both), so the line leaves it out.
    const std::string what = done && s.name == "stage1" && own ? stage1_what("") : s.what;
    std::printf("[%zu/%zu] %s%s\n", i + 1, nstages, what.c_str(), note.c_str());
    std::fflush(stdout);
    if (!count_warning.empty()) std::fprintf(stderr, "%s\n", count_warning.c_str());
    if (done) {
      if (old_run.is_object() && old_run.contains("stages") && old_run["stages"].contains(s.name))
        times[s.name] = old_run["stages"][s.name];
      continue;
    }
    // This stage runs: every later stage that reads from it (or from one of those) runs again
    // from scratch, so their records and stale files go now, before anything runs: a run
    // interrupted from here on never finds an old record beside a new input. A stage without a
    // record (the body's poses) runs every time and rewrites the same files (pose i depends on
    // the seed and i only), so it invalidates nothing.
    if (s.name == "stage1") {
      // A family stage 1 would refuse (a mesh of another topology added) must not cost the
      // run its records: refused here, before anything is removed.
      try {
        (void)load_family(own ? family_files : list_mesh_files(path("poses")));
      } catch (const Error& e) {
        throw Error("demo: stage 1 cannot train on " + meshes_of + ": " + e.what() + "; nothing in " + c.out +
                    " was removed");
      }
    }
    if (!s.done_file.empty()) {
      // Its own record first: a kill between the stage's outputs and its record (written last,
      // by rename) must not leave the old record beside them.
      fs::remove(s.done_file, ec);
      std::set<std::string> changed = {s.name};
      for (size_t j = i + 1; j < stages.size(); ++j) {
        const Stage& d = stages[j];
        if (std::none_of(d.after.begin(), d.after.end(), [&](const std::string& a) { return changed.count(a) > 0; }))
          continue;
        changed.insert(d.name);
        if (!d.done_file.empty() && fs::exists(d.done_file, ec)) invalidated.emplace(d.name, s.name);
        if (!d.done_file.empty()) fs::remove(d.done_file, ec);
        for (const auto* files : {&d.outputs, &d.stale})
          for (const std::string& f : *files) fs::remove(dir / f, ec);
      }
    }
    const auto t0 = std::chrono::steady_clock::now();
    run_stage(s.name, s.args, s.stdout_to);
    times[s.name] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    nlohmann::ordered_json partial = {{"name", run_name}, {"stages", times}};
    write_json_atomic(dir / "run.json", partial);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_all).count();

  const nlohmann::json ev = read_json(dir / "evaluate.json");
  const nlohmann::json rs = read_json(dir / "resolve" / "summary.json");
  const nlohmann::json bd = read_json(dir / "bench_detect.json");
  const nlohmann::json em = read_json(dir / "embedding.json");
  const nlohmann::json ag = read_json(dir / "augment.json");
  // The meshes stage 1 was trained on (and held out): the family as it was then.
  const double trained_poses = stage1_poses(em);
  const size_t trained_meshes = std::isfinite(trained_poses) ? size_t(trained_poses) : family_meshes;
  nlohmann::ordered_json summary = {
      {"classify", num(ev, "classify")},
      {"fp_rate", num(ev, "fp_rate")},
      {"fn_rate", num(ev, "fn_rate")},
      {"collision_share", num(ev, "collision_share")},
      {"certified_rate", num(rs, "certified_rate")},
      {"certified_by_rounds_rate", num(rs, "certified_by_rounds_rate")},
      {"fallback_rate", num(rs, "fallback_rate")},
      {"classifier_success", num(rs, "classifier_success_rate")},
      {"drift_mm", num(rs, "drift_mm")},
      {"median_ms", num(rs, "median_ms")},
      {"learned_us_per_sample", num(bd, "learned_us_per_sample")},
      {"speedup_vs_fcl_paper", num(bd, "speedup_from_meshes", "fcl_paper")},
      {"speedup_vs_exact", num(bd, "speedup_from_meshes", "ours")},
  };
  for (auto& [k, v] : summary.items())
    if (v.is_number() && std::isnan(v.get<double>())) v = nullptr;
  nlohmann::ordered_json run = {{"name", run_name},
                                {"mesh", own ? "the family " + family + " (" + std::to_string(trained_meshes) + " meshes)"
                                             : std::string("MakeHuman body, decimated to 2500 vertices")},
                                {"settings", settings},
                                {"stages", times},
                                {"wall_s", wall},
                                {"summary", summary},
                                {"embedding", em},
                                {"augment", ag}};
  write_json_atomic(dir / "run.json", run);
  std::printf("[%zu/%zu] write the report\n", nstages, nstages);
  std::fflush(stdout);
  const auto t_report = std::chrono::steady_clock::now();
  run_stage("report", {"report", "--run", c.out});
  run["stages"]["report"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_report).count();
  write_json_atomic(dir / "run.json", run);

  auto pct = [](const nlohmann::json& j, const char* k) {
    return j.is_object() && j.contains(k) && j[k].is_number() ? 100 * j[k].get<double>() : NAN;
  };
  std::printf("\ndemo finished in %.0f s (this run; stages kept from earlier runs not counted)\n", wall);
  std::printf("  learned detector: classify %.1f%%, false positives %.1f%%, false negatives %.1f%% "
              "(validation, %.0f%% colliding)\n",
              pct(ev, "classify"), pct(ev, "fp_rate"), pct(ev, "fn_rate"), pct(ev, "collision_share"));
  std::printf("  response: %.0f%% certified collision-free by the exact detector (%.0f%% by the "
              "learned constraint, %.0f%% by the exact fallback; classifier success %.0f%%), "
              "drift %.1f mm, median %.0f ms per pose\n",
              pct(rs, "certified_rate"), pct(rs, "certified_by_rounds_rate"),
              pct(rs, "fallback_rate"), pct(rs, "classifier_success_rate"), num(rs, "drift_mm"),
              num(rs, "median_ms"));
  std::printf("  timing: %.1f us per pose learned, %.0fx faster than FCL as the paper used it, "
              "%.1fx than our exact detector\n",
              num(bd, "learned_us_per_sample"), num(bd, "speedup_from_meshes", "fcl_paper"),
              num(bd, "speedup_from_meshes", "ours"));
  std::printf("  report: %s\n", (dir / "report" / "index.html").string().c_str());
}

}  // namespace

void register_demo(CLI::App& app) {
  auto c = std::make_shared<DemoCli>();
  CLI::App* d = app.add_subcommand(
      "demo",
      "The whole pipeline on the built-in MakeHuman body (or, with --family, on a family of your "
      "own): poses, stage 1, labelled samples, stage 2, evaluation, timing, certified collision "
      "response and the HTML report (resumable: rerun to continue)");
  d->add_option("--out", c->out, "run folder")->capture_default_str();
  d->add_option("--family", c->family,
                "a folder of meshes of one topology (OBJ/PLY/OFF) to run the pipeline on instead of "
                "the built-in body's sampled poses");
  d->add_option("--unit-mm", c->unit_mm,
                "millimetres per mesh unit, for the reported errors and drifts (default 100 for the "
                "built-in body, in decimetres; 1000 for a --family, metres)")
      ->check(cli::positive_number());
  d->add_option("--z0", c->z0, "stage 1's domains |Z0|")->capture_default_str()->check(positive_integer(4096));
  d->add_flag("--quick", c->quick, "a small run (under a minute on an idle machine; for CI)");
  d->add_option("--seed", c->seed, "random seed of every stage")->capture_default_str()->check(cli::seed_value());
  d->add_option("--poses", c->poses, "training poses (default 150, quick 48)")
      ->check(non_negative_integer());
  d->add_option("--samples", c->samples, "labelled latent samples (default 20000, quick 3000)")
      ->check(non_negative_integer(LLONG_MAX));
  d->add_option("--resolve", c->resolve, "colliding poses to resolve (default 100, quick 10)")
      ->check(non_negative_integer());
  d->add_option("--activation", c->activation, "detector activation: relu | silu | softplus")
      ->capture_default_str()
      ->check(CLI::IsMember({"relu", "silu", "softplus"}));
  d->add_option("--contact-regions", c->contact_regions,
                "R: label the samples' contact types with R body regions and train the detector's "
                "contact head on them (0: the paper's classifier)")
      ->capture_default_str()
      ->check(integer_from_to(0, 256));
  d->callback([c] { run_demo(*c); });
}

}  // namespace lcol::cli
