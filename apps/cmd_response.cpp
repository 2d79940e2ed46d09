// Collision response:
//   lcollision resolve --model MODEL_DIR --detector DETECTOR [--detector D2 ...]
//                      (--input MESH|FOLDER ... | --latent FILE | --random N --seed S)
//                      --out DIR [--json] [--threshold 0.5] [--min-threshold 0.05] [--rounds 2]
//                      [--max-iterations 200] [--algorithm slsqp|auglag] [--metric latent|mesh]
//                      [--threads 1]
//                      [--no-fallback] [--fallback-steps 12] [--no-local-fallback]
//                      [--no-push-fallback]
//                      [--no-refine] [--refine-steps 10]
// Writes DIR/<id>_in.obj (the decoded start code Z*), DIR/<id>_out.obj (the response; with
// --input both are moved to the input's centroid, poses.json "frame": "input"; ids: the input
// files' stems, or longer names where stems clash),
// DIR/poses.json, DIR/summary.json and the paper's Figures 4 and 5 as SVG
// (DIR/fig4_iterations_time.svg, DIR/fig5_energy_change.svg).
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <optional>
#include <cmath>
#include <limits>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>
#include <nlohmann/json.hpp>

#include "cli_checks.h"
#include "cli_io.h"
#include "commands.h"
#include "detector_cli.h"
#include "mesh/atomic_file.h"
#include "mesh/output_lock.h"
#include "mesh/errors.h"
#include "mesh/family.h"
#include "mesh/io.h"
#include "mesh/json_file.h"
#include "mesh/reader_util.h"
#include "nn/detector.h"
#include "nn/pose_space.h"
#include "progress.h"
#include "report/plots.h"
#include "response/exact.h"
#include "response/keep_detail.h"
#include "response/sequence.h"
#include "mesh/stats.h"
#include "response/resolve.h"

namespace fs = std::filesystem;

namespace lcol::cli {
namespace {

struct ResolveCli {
  std::string model, latent, out, algorithm = "slsqp", metric = "latent";
  // --input: mesh files and folders as given; `input_files`: the files they name (a folder's
  // mesh files in natural order), set by run_resolve.
  std::vector<std::string> inputs, input_files;
  std::vector<std::string> detectors;
  long long random = 0, max_draws = 0;
  unsigned long long seed = 0;
  ResolveOptions opt;
  int threads = 1;
  double unit_mm = 1000;  // millimetres per mesh unit (drift_mm)
  bool json = false;
  bool keep_detail = false;  // --keep-detail (with --input)
  bool sequence = false;     // --sequence: the starts are the frames of one animation, in order
  double smooth = 1;         // --smooth SIGMA (frames; 0: off): smooth_corrections after --sequence's frames
  bool smooth_given = false; // --smooth was on the command line
  int smooth_passes = 10;    // --smooth-passes
  int smooth_release = 3;    // --smooth-release
  int detail_rechecks = 10;  // --detail-rechecks: release rounds of --keep-detail's plain answer
};

// Atomically; ids from file names that are not UTF-8 get U+FFFD (json_text).
void write_json(const std::string& path, const nlohmann::ordered_json& js) {
  write_file_atomic(path, json_text(js, 1) + "\n");
}

struct Start {
  std::string id;
  std::string file;  // --input only: the mesh file (poses.json "file")
  Eigen::VectorXf z;
  double embedding_rms = -1;  // --input only
  // --input only: the output is moved by `offset` (the input's centroid minus the
  // reference's, where decoding puts it), so it lies where the input mesh lay.
  bool at_input = false;
  Vec3 offset = Vec3::Zero();
  // LatentBox::excess of z: 0 inside the box the detector was trained on, else how far
  // outside in box widths (set once the starts are read).
  double box_excess = 0;
  // --input only: the input mesh, when it is itself exactly collision-free (then it is the
  // answer, unmoved, whatever its encoding decodes to).
  std::optional<Vertices> free_input;
  // --input --keep-detail: the input mesh as read, and its exact check.
  std::optional<Vertices> input;
  ExactCheck input_check;
};

// --latent FILE: one code per line, latent_dim numbers separated by spaces, tabs or commas;
// '#' starts a comment (to the end of the line), so blank and comment lines are skipped.
// Numbers are parsed as double and must be finite float32 values. Ids: the row number, from 0.
std::vector<Start> read_latent_file(const std::string& path, int L) {
  // LineReader: a special file is refused at once, a line past 1 MiB is a ParseError.
  detail::LineReader in(path, "a file of codes");
  std::vector<Start> starts;
  std::string_view view;
  while (in.next_line(view)) {
    const std::int64_t lineno = in.line();
    std::string line(view);
    if (const size_t hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    for (char& ch : line)
      if (ch == ',' || ch == '\t' || ch == '\r') ch = ' ';
    const size_t first = line.find_first_not_of(' ');
    if (first == std::string::npos) continue;
    std::istringstream ls(line);
    std::vector<float> v;
    std::string tok;
    while (ls >> tok) {
      char* endp = nullptr;
      const double x = std::strtod(tok.c_str(), &endp);
      if (endp == tok.c_str() || *endp != '\0')
        throw ParseError(path, lineno, "'" + tok.substr(0, 40) + "' is not a number");
      if (!std::isfinite(x))
        throw ParseError(path, lineno, "coordinate " + std::to_string(v.size()) + " is not finite (" + tok.substr(0, 40) + ")");
      if (std::abs(x) > double(std::numeric_limits<float>::max()))
        throw ParseError(path, lineno, "coordinate " + std::to_string(v.size()) + " (" + tok.substr(0, 40) +
                                           ") is out of the float32 range of codes");
      v.push_back(float(x));
      if (int(v.size()) > L) break;
    }
    if (int(v.size()) != L)
      throw ParseError(path, lineno, "expected " + std::to_string(L) + " numbers (the model's latent_dim), got " +
                                         (int(v.size()) > L ? "more" : std::to_string(v.size())));
    Start s;
    s.id = std::to_string(starts.size());
    s.z = Eigen::Map<const Eigen::VectorXf>(v.data(), L);
    starts.push_back(std::move(s));
  }
  if (starts.empty()) throw ParseError(path, in.line(), "no codes");
  return starts;
}

struct LoadedDetector {
  std::string path, label;
  CollisionDetectorNet net;
};

// The index a run writes before its first mesh and removes once poses.json is written: the ids
// it is writing, so that the meshes of a run killed before its poses.json can be found.
constexpr const char* kPendingIndex = "poses.pending.json";

// A name usable as a file stem or folder inside the output folder: not empty, ".", ".." or a path.
bool plain_name(const std::string& s) { return !s.empty() && s.find('/') == std::string::npos && s != "." && s != ".."; }

// The ids an index file (poses.json: [{"id": ...}, ...]; poses.pending.json: ["id", ...])
// lists, or none when it is missing or not such a file. Ids that are no plain file stem are
// skipped.
std::vector<std::string> listed_ids(const fs::path& index) {
  std::vector<std::string> ids;
  std::error_code ec;
  if (!fs::is_regular_file(index, ec)) return ids;
  nlohmann::json old;
  try {
    old = read_json_file(index.string());
  } catch (const std::exception&) {
    return ids;
  }
  if (!old.is_array()) return ids;
  for (const auto& p : old) {
    const nlohmann::json* id = p.is_object() && p.contains("id") ? &p["id"] : &p;
    if (!id->is_string()) continue;
    if (plain_name(id->get<std::string>())) ids.push_back(id->get<std::string>());
  }
  return ids;
}

// The files an earlier resolve run wrote into `dir`, removed before a new run writes there, so
// that the folder never mixes two runs' meshes beside one poses.json: the meshes its poses.json
// lists (or, for a run killed before writing it, its poses.pending.json), its JSON and figures,
// and for an earlier run with several detectors (summary.json's "detectors") each detector's
// folder the same way (then the folder itself, when nothing else is left in it). Nothing else
// is touched, and never a file in `keep` (this run's inputs: `--input DIR/0_out.obj --out DIR`
// reads a file the earlier run wrote).
void remove_earlier_run(const std::string& dir, const std::vector<std::string>& keep) {
  const fs::path d(dir);
  std::error_code ec;
  auto kept = [&](const fs::path& f) {
    for (const std::string& k : keep) {
      std::error_code e;
      if (!k.empty() && fs::equivalent(f, k, e)) return true;
    }
    return false;
  };
  auto remove = [&](const fs::path& f) {
    if (!kept(f)) fs::remove(f, ec);
  };
  std::vector<std::string> ids = listed_ids(d / "poses.json");
  for (const std::string& id : listed_ids(d / kPendingIndex)) ids.push_back(id);
  for (const std::string& id : ids) {
    remove(d / (id + "_in.obj"));
    remove(d / (id + "_out.obj"));
  }
  // An earlier run with several detectors: DIR/<label>/ each, listed in DIR/summary.json.
  bool several = false;
  try {
    if (fs::is_regular_file(d / "summary.json", ec)) {
      const nlohmann::json sum = read_json_file((d / "summary.json").string());
      several = sum.is_object() && sum.contains("detectors") && sum["detectors"].is_array();
      if (several)
        for (const auto& e : sum["detectors"]) {
          if (!e.is_object() || !e.contains("dir") || !e["dir"].is_string()) continue;
          const std::string sub = e["dir"].get<std::string>();
          if (!plain_name(sub) || !fs::is_directory(d / sub, ec)) continue;
          remove_earlier_run((d / sub).string(), keep);
          if (fs::is_empty(d / sub, ec)) fs::remove(d / sub, ec);
        }
    }
  } catch (const std::exception&) {
    // Not a resolve summary: left as it is.
  }
  // Only a resolve run's own files go: a summary.json or poses.json of something else stays.
  if (ids.empty() && !several) return;
  for (const char* f : {"poses.json", kPendingIndex, "summary.json", "fig4_iterations_time.svg", "fig5_energy_change.svg",
                        "fig_sequence.svg"})
    remove(d / f);
}

// The files this run reads that an output folder may hold (never removed from it).
std::vector<std::string> run_inputs(const ResolveCli& c) {
  std::vector<std::string> inputs = c.input_files;
  inputs.push_back(c.latent);
  inputs.insert(inputs.end(), c.detectors.begin(), c.detectors.end());
  return inputs;
}

// Resolves every start with one detector into `dir`; returns the summary (also written).
nlohmann::ordered_json resolve_all(const ResolveCli& c, const PoseSpace& space,
                                   const SelfCollisionDetector& exact, const LoadedDetector& d,
                                   const std::vector<Start>& starts, const std::string& dir,
                                   long long draws) {
  const CollisionDetectorNet& net = d.net;
  const Resolver resolver(space, net, exact, c.opt);
  make_output_folder(dir, "--out");
  remove_earlier_run(dir, run_inputs(c));
  {
    nlohmann::ordered_json pending = nlohmann::ordered_json::array();
    for (const Start& s : starts) pending.push_back(s.id);
    write_json((fs::path(dir) / kPendingIndex).string(), pending);
  }
  nlohmann::ordered_json poses = nlohmann::ordered_json::array();
  std::vector<double> iters, ms, drift, decrease, change, details;
  long long solved = 0, certified = 0, classified = 0, fallback = 0, pushed = 0, free_starts = 0;
  long long free_decodes = 0;  // --keep-detail: colliding inputs whose decoded start is free
  long long by_residual = 0;   // --keep-detail: answers of the residual response
  // --sequence: the previous frame's answer code (the next frame's fallback anchor when its
  // mesh is free) and what its meshes were, for the frame-to-frame figures.
  Eigen::VectorXf previous;
  SequenceMotion motion;
  long long given_anchors = 0;
  // --smooth: every frame's written meshes and whether its answer is exactly free.
  const bool smoothing = c.sequence && c.smooth > 0;
  std::vector<Vertices> frames_in, frames_out;
  std::vector<bool> frames_free;
  Progress prog("resolve " + d.label, (long long)starts.size(), "poses");
  for (const Start& s : starts) {
    const float* anchor = c.sequence && previous.size() > 0 ? previous.data() : nullptr;
    // --keep-detail with a colliding input: the residual and the plain response, the one that
    // moves the input less (response/keep_detail.h).
    std::optional<InputResponse> kept;
    if (c.keep_detail && s.input && !s.free_input)
      kept = resolve_keeping_detail(resolver, space, exact, *s.input, s.z.data(), c.detail_rechecks, anchor);
    const ResolveResult r = kept ? kept->result
                            : s.free_input ? resolver.as_is(s.z.data(), *s.free_input)
                                           : resolver.solve(s.z.data(), nullptr, anchor);
    Vertices before = r.mesh_before, after = r.mesh_after;
    bool placed = s.free_input.has_value();  // the input itself, in its own frame
    int exact_checks = r.exact_checks;
    if (kept) {
      placed = kept->placed;
    } else if (s.at_input && !placed) {
      // The file written is the one certified, in the input's frame (response/keep_detail.h).
      PlacedResponse pl = place_in_input_frame(exact, r, s.offset.transpose());
      before = std::move(pl.before), after = std::move(pl.after), placed = pl.placed;
      exact_checks += pl.exact_checks;
    }
    // What the pose reports: the decoded start and answer, or with --keep-detail the input
    // and the answer that keeps its detail (response/keep_detail.h).
    bool certified_out = r.certified;
    double energy_before = r.energy_before, energy_after = r.energy_after, drift_mm = 0;
    int pairs_before = r.pairs_before, pairs_after = r.pairs_after;
    double milliseconds = r.milliseconds;  // with --keep-detail's checks
    double detail = -1;       // --keep-detail only
    bool from_input = false;  // before is the input itself (--keep-detail)
    if (c.keep_detail && s.free_input) {
      detail = 1;
    } else if (kept && placed) {
      before = *s.input;
      after = kept->mesh;
      detail = kept->detail;
      energy_before = s.input_check.energy, pairs_before = s.input_check.pairs;
      certified_out = kept->certified;
      if (kept->certified) energy_after = kept->check.energy, pairs_after = kept->check.pairs;
      exact_checks = kept->exact_checks;
      from_input = true;
    } else if (kept) {
      // The answer stayed where it was decoded (see `placed`): no detail added.
      before = r.mesh_before, after = kept->mesh, detail = 0;
      exact_checks = kept->exact_checks;
    }
    // With --keep-detail a colliding input whose decoded start is already free ran no round:
    // its answer is the input released around its own collisions (free_decode), not a start
    // "free as given".
    const std::string status = kept ? kept->solver_status : r.solver_status;
    const bool free_decode = status == "free_decode";
    write_obj((fs::path(dir) / (s.id + "_in.obj")).string(), before, space.faces());
    write_obj((fs::path(dir) / (s.id + "_out.obj")).string(), after, space.faces());
    drift_mm = c.unit_mm * (from_input ? mean_displacement(before, after) : mean_displacement(r.mesh_before, r.mesh_after));
    nlohmann::ordered_json p = {{"id", s.id},
                                {"certified", certified_out},
                                {"fallback", r.fallback},
                                {"fallback_domains", r.fallback_domains},
                                {"pushed", r.pushed},
                                {"refine_t", r.refine_t},
                                {"solver_success", r.solver_success},
                                {"classifier_success", r.classifier_success},
                                {"solver_status", status},
                                {"iterations", r.iterations},
                                {"ms", milliseconds},
                                {"rounds", r.rounds},
                                {"exact_checks", exact_checks},
                                {"threshold", r.threshold},
                                {"probability_before", net.probability(s.z.data())},
                                {"probability_after", r.constraint},
                                {"distance", r.distance},
                                {"energy_before", energy_before},
                                {"energy_after", energy_after},
                                {"pairs_before", pairs_before},
                                {"pairs_after", pairs_after},
                                {"drift_mm", drift_mm}};
    if (detail >= 0) p["detail"] = detail;
    if (c.keep_detail) p["by_residual"] = kept && kept->by_residual;
    // 0 inside the latent box the detector was trained on; else how far outside, in box widths.
    p["box_excess"] = s.box_excess;
    if (s.embedding_rms >= 0) p["embedding_rms"] = s.embedding_rms;
    if (!s.file.empty()) p["file"] = s.file;
    if (s.at_input) p["frame"] = placed ? "input" : "reference";
    if (c.sequence) p["given_anchor"] = r.given_anchor;
    poses.push_back(p);
    if (c.sequence) {
      motion.add(before, after);
      given_anchors += r.given_anchor;
      if (smoothing) frames_in.push_back(before), frames_out.push_back(after), frames_free.push_back(certified_out);
      // An uncertified answer is no anchor; a free frame's code is (its decode is checked).
      if (certified_out) previous = r.Z;
      else previous.resize(0);
    }
    solved += r.solver_success;
    free_starts += status == "free_start";
    free_decodes += free_decode;
    by_residual += kept && kept->by_residual;
    certified += certified_out;
    classified += r.classifier_success;
    fallback += r.fallback;
    pushed += r.pushed;
    iters.push_back(r.iterations);
    ms.push_back(milliseconds);
    drift.push_back(drift_mm);
    if (detail >= 0) details.push_back(detail);
    if (energy_before > 0) {
      decrease.push_back((energy_before - energy_after) / energy_before);
      change.push_back((energy_after - energy_before) / energy_before);
    }
    prog.add();
    prog.draw();
  }
  prog.finish();
  // --smooth (response/sequence.h): the corrections filtered over the frames where the exact
  // detector certifies it; the frames changed get their _out.obj again.
  std::optional<SmoothedSequence> smoothed;
  SequenceMotion motion_smoothed;
  double smooth_ms = 0;
  if (smoothing) {
    const auto t0 = std::chrono::steady_clock::now();
    SmoothOptions so;
    so.sigma = c.smooth;
    so.passes = c.smooth_passes;
    so.release_rechecks = c.smooth_release;
    smoothed = smooth_corrections(exact, frames_in, frames_out, frames_free, so);
    smooth_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    for (size_t t = 0; t < starts.size(); ++t) {
      const Vertices& A = smoothed->answers[t];
      nlohmann::ordered_json& p = poses[t];
      p["smoothed"] = bool(smoothed->changed[t]);
      p["exact_checks"] = p["exact_checks"].get<int>() + smoothed->exact_checks[t];
      if (smoothed->changed[t]) {
        write_obj((fs::path(dir) / (starts[t].id + "_out.obj")).string(), A, space.faces());
        drift[t] = c.unit_mm * mean_displacement(frames_in[t], A);
        p["drift_mm"] = drift[t];
      }
      motion_smoothed.add(frames_in[t], A);
    }
  }
  const SequenceMotion& motion_out = smoothed ? motion_smoothed : motion;
  const double n = double(starts.size());
  long long outside = 0;
  for (const Start& s : starts) outside += s.box_excess > 0;
  nlohmann::ordered_json sum = {
      {"detector", d.path},
      {"poses", starts.size()},
      {"solver_success_rate", solved / n},
      {"certified_rate", certified / n},
      // Certified by a round (the learned constraint alone), by the exact fallback, free as
      // given (solver_status free_start: returned unmoved, no round run), or with --keep-detail
      // by the detail's release alone (free_decode: the input collides, its decode does not).
      {"certified_by_rounds_rate", (certified - fallback - free_starts - free_decodes) / n},
      {"fallback_rate", fallback / n},
      {"free_start_rate", free_starts / n},
      {"free_decode_rate", free_decodes / n},
      // Of those, the poses whose answer is the push fallback's (nearer than the anchor's).
      {"pushed_rate", pushed / n},
      {"classifier_success_rate", classified / n},
      // null when no start collided (nothing to decrease).
      {"energy_decrease", decrease.empty() ? std::numeric_limits<double>::quiet_NaN() : mean(decrease)},
      // The mean is dominated by the few uncertified poses whose energy grew; the median is
      // the typical pose.
      {"energy_decrease_median", decrease.empty() ? std::numeric_limits<double>::quiet_NaN() : median(decrease)},
      {"drift_mm", mean(drift)},
      {"drift_mm_median", median(drift)},
      {"unit_mm", c.unit_mm},
      {"median_iterations", median(iters)},
      {"median_ms", median(ms)},
      {"mean_iterations", mean(iters)},
      {"mean_ms", mean(ms)},
      {"threshold", c.opt.threshold},
      {"min_threshold", c.opt.min_threshold},
      {"max_rounds", c.opt.max_rounds},
      {"algorithm", to_string(c.opt.algorithm)},
      {"metric", to_string(c.opt.metric)},
      {"keep_in_box", c.opt.keep_in_box},
      {"exact_fallback", c.opt.exact_fallback && resolver.has_anchor()},
      {"local_fallback", c.opt.local_fallback},
      {"push_fallback", c.opt.push_fallback},
      {"exact_refine", c.opt.exact_refine},
      {"keep_detail", c.keep_detail},
      {"activation", to_string(net.activation())},
      {"latent_dim", space.latent_dim()},
      // Starts outside the latent box (poses.json's box_excess > 0): the detector's answers
      // there are extrapolations; the exact check still certifies every answer.
      {"starts_outside_box", outside}};
  if (!c.input_files.empty()) {
    // One input: its embedding error; several: the largest, and their mean.
    double worst = 0, total = 0;
    for (const Start& s : starts) worst = std::max(worst, s.embedding_rms), total += s.embedding_rms;
    sum["embedding_rms"] = worst;
    if (starts.size() > 1) sum["embedding_rms_mean"] = total / double(starts.size());
  }
  // --keep-detail: the mean share of the inputs' own geometry kept (poses.json "detail").
  if (c.keep_detail) sum["detail_mean"] = mean(details);
  if (c.keep_detail) sum["by_residual_rate"] = by_residual / n;
  if (c.random > 0) {
    sum["seed"] = c.seed;
    sum["draws"] = draws;
  }
  if (c.sequence) {
    // response/sequence.h: the correction's change between frames and the second differences
    // of the written meshes (<id>_in.obj, <id>_out.obj), in mm.
    // A figure with no frame to be taken over (jumps: 2 frames or more; accelerations: 3) is null.
    const SequenceMotion::Summary m = motion_out.summary();
    const auto mm = [&](double v, int need) {
      return m.frames >= need ? nlohmann::ordered_json(c.unit_mm * v) : nlohmann::ordered_json(nullptr);
    };
    sum["sequence"] = {
        {"frames", m.frames},
        {"given_anchor_rate", given_anchors / n},
        {"correction_jump_mm", mm(m.jump_mean, 2)},
        {"correction_jump_mm_median", mm(m.jump_median, 2)},
        {"correction_jump_mm_max", mm(m.jump_max, 2)},
        {"correction_jump_max_id", m.jump_max_frame >= 0 ? nlohmann::ordered_json(starts[size_t(m.jump_max_frame)].id)
                                                         : nlohmann::ordered_json(nullptr)},
        {"acceleration_in_mm", mm(m.acceleration_in, 3)},
        {"acceleration_out_mm", mm(m.acceleration_out, 3)}};
    if (smoothed) {
      const SequenceMotion::Summary u = motion.summary();
      sum["sequence"]["smooth"] = {{"sigma_frames", c.smooth},
                                   {"passes", c.smooth_passes},
                                   {"release_rechecks", c.smooth_release},
                                   {"frames_changed", smoothed->frames_changed},
                                   {"exact_checks", smoothed->total_checks},
                                   {"ms", smooth_ms},
                                   {"correction_jump_mm_unsmoothed", mm(u.jump_mean, 2)},
                                   {"correction_jump_mm_max_unsmoothed", mm(u.jump_max, 2)},
                                   {"acceleration_out_mm_unsmoothed", mm(u.acceleration_out, 3)}};
    }
  }
  write_json((fs::path(dir) / "poses.json").string(), poses);
  write_json((fs::path(dir) / "summary.json").string(), sum);
  std::error_code ec;
  fs::remove(fs::path(dir) / kPendingIndex, ec);
  if (c.sequence && motion_out.frames() > 0) {
    // Per frame: the correction's size and its change from the frame before (mm); with
    // --smooth also the correction before smoothing.
    LineSeries size{"correction |out - in| (mean over the vertices)", "#4a7bd0", {}, {}};
    LineSeries jump{"its change from the previous frame", "#d0704a", {}, {}};
    LineSeries raw{"the correction before --smooth", "#9a9a9a", {}, {}};
    for (int t = 0; t < motion_out.frames(); ++t) {
      size.x.push_back(t);
      size.y.push_back(c.unit_mm * motion_out.corrections()[size_t(t)]);
      if (smoothed) raw.x.push_back(t), raw.y.push_back(c.unit_mm * motion.corrections()[size_t(t)]);
      if (t > 0) jump.x.push_back(t), jump.y.push_back(c.unit_mm * motion_out.jumps()[size_t(t) - 1]);
    }
    jump.dashed = true;
    raw.dashed = true;
    LinePlotOptions po;
    po.title = "The response along the sequence (" + std::to_string(motion_out.frames()) + " frames" +
               (smoothed ? ", smoothed" : "") + ")";
    po.xlabel = "frame";
    po.ylabel = "mm";
    std::vector<LineSeries> series = {size, jump};
    if (smoothed) series.push_back(raw);
    write_text_atomic((fs::path(dir) / "fig_sequence.svg").string(), line_plot_svg(series, po));
  }
  // The paper's Figures 4 and 5: iterations x time per solve, relative energy change.
  if (!iters.empty()) {
    const double imax = *std::max_element(iters.begin(), iters.end());
    const double tmax = *std::max_element(ms.begin(), ms.end());
    write_text_atomic((fs::path(dir) / "fig4_iterations_time.svg").string(),
                      histogram2d_svg(Histogram2D::of(iters, ms, 20, 20, 0, std::max(1.0, imax),
                                                      0, std::max(1e-3, tmax)),
                                      "Iterations and time per solve (" +
                                          std::to_string(iters.size()) + " poses)",
                                      "iterations (classifier evaluations)", "time (ms)"));
    write_text_atomic((fs::path(dir) / "fig5_energy_change.svg").string(),
                      histogram_svg(Histogram::of(change, 20, -1, 0.5),
                                    "Relative change of the penetration energy (" +
                                        std::to_string(change.size()) + " colliding poses)",
                                    "(E_after - E_before) / E_before"));
  }
  return sum;
}

void print_summary(const nlohmann::ordered_json& sum, const std::string& dir) {
  std::string parts;
  if (sum["free_start_rate"].get<double>() > 0)
    parts += ", " + percent_text(sum["free_start_rate"].get<double>(), 1) + " free as given";
  if (sum["free_decode_rate"].get<double>() > 0)
    parts += ", " + percent_text(sum["free_decode_rate"].get<double>(), 1) + " by releasing the input's detail (decode already free)";
  std::printf("resolved %d pose%s into %s: certified %.1f%% (%.1f%% by the learned constraint, "
              "%.1f%% by the exact fallback%s), solver success %.1f%%, energy decrease %s, "
              "drift %.3g mm, median %.0f iterations, %.3g ms\n",
              sum["poses"].get<int>(), sum["poses"].get<int>() == 1 ? "" : "s", dir.c_str(),
              100 * sum["certified_rate"].get<double>(),
              100 * sum["certified_by_rounds_rate"].get<double>(),
              100 * sum["fallback_rate"].get<double>(),
              parts.c_str(),
              100 * sum["solver_success_rate"].get<double>(),
              percent_text(sum["energy_decrease"].get<double>(), 1).c_str(), sum["drift_mm"].get<double>(),
              sum["median_iterations"].get<double>(), sum["median_ms"].get<double>());
  if (sum.contains("sequence")) {
    const auto& q = sum["sequence"];
    char buf[512] = "";
    if (!q["correction_jump_mm"].is_null())
      std::snprintf(buf, sizeof buf, ": the correction changes %.3g mm per frame (median %.3g, most %.3g mm into %s)",
                    q["correction_jump_mm"].get<double>(), q["correction_jump_mm_median"].get<double>(),
                    q["correction_jump_mm_max"].get<double>(), q["correction_jump_max_id"].get<std::string>().c_str());
    std::string line = "  sequence of " + std::to_string(q["frames"].get<int>()) + " frame" +
                       (q["frames"].get<int>() == 1 ? "" : "s") + buf;
    if (!q["acceleration_out_mm"].is_null()) {
      std::snprintf(buf, sizeof buf, ", acceleration %.3g mm per frame^2 out against %.3g in",
                    q["acceleration_out_mm"].get<double>(), q["acceleration_in_mm"].get<double>());
      line += buf;
    }
    if (q.contains("smooth")) {
      const auto& m = q["smooth"];
      std::snprintf(buf, sizeof buf, "; --smooth changed %d frame%s", m["frames_changed"].get<int>(),
                    m["frames_changed"].get<int>() == 1 ? "" : "s");
      line += buf;
      if (!m["correction_jump_mm_unsmoothed"].is_null()) {
        std::snprintf(buf, sizeof buf, " (change per frame %.3g mm before)", m["correction_jump_mm_unsmoothed"].get<double>());
        line += buf;
      }
    }
    std::printf("%s\n", line.c_str());
  }
}

// The folder name of a detector's results with several --detector: its file stem ("detector"
// where the stem is no usable folder name: empty, ".", "..", a leading '-'), made unique among
// the earlier ones by _2, _3, ...
std::string detector_label(const std::string& path, const std::vector<LoadedDetector>& earlier) {
  std::string stem = fs::path(path).stem().string();
  if (stem.empty() || stem == "." || stem == ".." || stem[0] == '-' || stem[0] == '.') stem = "detector";
  auto taken = [&](const std::string& l) {
    for (const LoadedDetector& o : earlier)
      if (o.label == l) return true;
    return false;
  };
  std::string label = stem;
  for (int k = 2; taken(label); ++k) label = stem + "_" + std::to_string(k);
  return label;
}

void run_resolve(ResolveCli c) {
  const int sources = int(!c.inputs.empty()) + int(!c.latent.empty()) + int(c.random > 0);
  if (sources != 1)
    throw InvalidArgument("resolve: give exactly one of --input MESH|FOLDER..., --latent FILE or --random N (N >= 1)");
  if (c.keep_detail && c.inputs.empty())
    throw InvalidArgument("resolve: --keep-detail needs --input (a code has no mesh of its own to keep the detail of)");
  if (c.sequence && c.random > 0)
    throw InvalidArgument("resolve: --sequence needs the frames of an animation (--input or --latent), not --random draws");
  if (c.smooth_given && c.smooth > 0 && !c.sequence)
    throw InvalidArgument("resolve: --smooth needs --sequence (it filters the corrections of an animation's frames)");
  // The files of --input (a folder: its mesh files), each once, and their ids, before any work.
  std::vector<std::string> input_ids;
  std::map<std::pair<dev_t, ino_t>, std::string> input_nodes;  // each input file once, by inode
  std::vector<std::string> input_dirs;                           // the folders among the inputs
  if (!c.inputs.empty()) {
    auto add = [&](const std::string& f) {
      struct stat st;
      if (::stat(f.c_str(), &st) != 0) throw IoError(f, "cannot read (--input)");
      const auto [it, fresh] = input_nodes.emplace(std::make_pair(st.st_dev, st.st_ino), f);
      if (!fresh)
        throw InvalidArgument("--input: " + f + " is given twice" + (it->second == f ? "" : " (also as " + it->second + ")"));
      c.input_files.push_back(f);
    };
    for (const std::string& in : c.inputs) {
      std::error_code ec;
      if (fs::is_directory(in, ec)) {
        // The answers are written into --out: as an input folder, it would read them back.
        if (fs::equivalent(in, c.out, ec))
          throw InvalidArgument("--input " + in + " is the --out folder, where the answers are written; "
                                "choose another --out");
        input_dirs.push_back(in);
        for (const std::string& f : list_mesh_files(in)) add(f);
      } else {
        if (!fs::exists(in, ec)) throw IoError(in, "no such file or folder (--input)");
        add(in);
      }
    }
    // Ids name files (DIR/<id>_in.obj) and poses.json entries: valid UTF-8, never "." or "..",
    // unique after those replacements.
    input_ids = file_labels(c.input_files, "", "--input", "", /*number_clashes=*/true);
    for (std::string& id : input_ids) {
      id = replace_invalid_utf8(id, '_');
      if (!plain_name(id)) id = "input";  // "" or a "." / ".." stem (a stem holds no '/')
      // A file name holds 255 bytes: ID_out.obj and a numbering suffix must fit. Cut on a
      // character boundary (the id is valid UTF-8 here).
      constexpr size_t kMaxId = 200;
      if (id.size() > kMaxId) {
        size_t cut = kMaxId;
        while (cut > 0 && (static_cast<unsigned char>(id[cut]) & 0xc0) == 0x80) --cut;
        id.resize(cut);
      }
    }
    number_repeats(input_ids);
  }
  if (c.detectors.empty()) throw InvalidArgument("resolve: give --detector");
  c.opt.algorithm = parse_resolve_algorithm(c.algorithm);
  c.opt.metric = parse_resolve_metric(c.metric);
  if (c.opt.min_threshold > c.opt.threshold)
    throw InvalidArgument("resolve: --min-threshold (" + std::to_string(c.opt.min_threshold) +
                          ") must be at most --threshold (" + std::to_string(c.opt.threshold) + ")");
  set_detector_threads(c.threads);
  ModelFingerprint model_fp;
  const PoseSpace space = PoseSpace::load(c.model, model_fp);
  std::vector<LoadedDetector> dets;
  for (const std::string& path : c.detectors) {
    LoadedDetector d{path, detector_label(path, dets),
                     CollisionDetectorNet::load(path, space.latent_dim(), space.embedding().z0())};
    check_detector_model(d.net, path, c.model, &model_fp);
    dets.push_back(std::move(d));
  }
  const auto exact = make_exact_detector(space.faces(), space.reference());
  const int L = space.latent_dim();
  // No answer may replace an input (`--input U/walk.obj U/walk_out.obj --out U`): every mesh
  // this run will write, in every detector's folder, is checked against the inputs' inodes.
  for (size_t d = 0; d < dets.size() && !input_nodes.empty(); ++d) {
    const fs::path dir = dets.size() == 1 ? fs::path(c.out) : fs::path(c.out) / dets[d].label;
    for (const std::string& in : input_dirs) {
      std::error_code ec;
      if (fs::equivalent(in, dir, ec))
        throw InvalidArgument("--input " + in + " is " + dir.string() + ", where the answers of " + dets[d].path +
                              " are written; choose another --out");
    }
    for (size_t i = 0; i < input_ids.size(); ++i)
      for (const char* end : {"_in.obj", "_out.obj"}) {
        const std::string path = (dir / (input_ids[i] + end)).string();
        struct stat st;
        if (::stat(path.c_str(), &st) != 0) continue;
        const auto it = input_nodes.find(std::make_pair(st.st_dev, st.st_ino));
        if (it != input_nodes.end())
          throw InvalidArgument("--input " + it->second + " would be replaced by " + path + " (written for " +
                                c.input_files[i] + "); choose another --out");
      }
  }
  // Another run writing the same folder is refused before any work (two runs mixed their
  // meshes under one poses.json).
  make_output_folder(c.out, "--out");
  const OutputLock out_lock(c.out);

  std::vector<Start> starts;
  long long draws = 0;
  if (!c.input_files.empty()) {
    const double size = (space.reference().colwise().maxCoeff() - space.reference().colwise().minCoeff()).norm();
    Progress prog("resolve: reading the inputs", (long long)c.input_files.size(), "meshes");
    for (size_t i = 0; i < c.input_files.size(); ++i) {
      const std::string& file = c.input_files[i];
      const TriMesh m = read_mesh(file);
      const std::string why = topology_mismatch(m, TriMesh{space.reference(), space.faces()}, file,
                                                c.model + "/reference.obj");
      if (!why.empty()) throw TopologyError(why);
      const MatrixXfR Z = space.encode({m.V});
      Start s;
      s.id = input_ids[i];
      s.file = file;
      s.z = Z.row(0).transpose();
      // The decoder places the centroid at the reference's: compare up to that translation.
      Vertices back = space.decode_one(Z.row(0).data());
      back.rowwise() += (m.V.colwise().mean() - back.colwise().mean());
      s.embedding_rms = std::sqrt((back - m.V).rowwise().squaredNorm().mean());
      s.at_input = true;
      s.offset = (m.V.colwise().mean() - space.reference().colwise().mean()).transpose();
      const ExactCheck input_check = exact_check(*exact, m.V);
      if (!input_check.colliding) s.free_input = m.V;
      if (c.keep_detail) s.input = m.V, s.input_check = input_check;
      // An input the pose space cannot represent (scaled, rotated, another body) comes back as
      // a pose of the model near it: say so rather than answer quietly.
      if (s.embedding_rms > 0.02 * size)
        std::fprintf(stderr,
                     "resolve: warning: %s is far from the model's poses (embedding error %.3g mesh units, "
                     "%.1f%% of the reference's bounding-box diagonal): the answer is a pose of the model "
                     "near it, not the input moved; is it scaled or rotated against the training poses?\n",
                     file.c_str(), s.embedding_rms, 100 * s.embedding_rms / size);
      starts.push_back(std::move(s));
      prog.add();
      prog.draw();
    }
  } else if (!c.latent.empty()) {
    starts = read_latent_file(c.latent, L);
  } else {
    // The paper's protocol: random codes of the 1.2x box that the classifier calls colliding
    // and that truly collide; with several detectors, that every one of them calls colliding
    // (the same starts for all).
    const long long max_draws = c.max_draws > 0 ? c.max_draws : 1000 * c.random;
    Progress prog("resolve: drawing colliding poses", c.random, "poses");
    for (long long i = 0; (long long)starts.size() < c.random; ++i) {
      if (i >= max_draws)
        throw Error("resolve: only " + std::to_string(starts.size()) + " of " + std::to_string(i) +
                    " box samples are called colliding by the classifier and collide (wanted " +
                    std::to_string(c.random) + "; raise --max-draws)");
      ++draws;
      const MatrixXfR Z = space.box().sample(c.seed, i, 1);
      // The classifier's call, as in `evaluate`: colliding when p >= 0.5.
      bool called = true;
      for (const LoadedDetector& d : dets) called = called && d.net.probability(Z.row(0).data()) >= 0.5;
      if (!called) continue;
      if (!exact_check(*exact, space.decode_one(Z.row(0).data())).colliding) continue;
      Start st;
      st.id = std::to_string(i);
      st.z = Z.row(0).transpose();
      starts.push_back(std::move(st));
      prog.add();
      prog.draw();
    }
  }

  // Codes outside the box the detector was trained on get a warning (stderr; the run goes on).
  {
    long long outside = 0;
    double worst = 0;
    for (Start& s : starts) {
      s.box_excess = space.box().excess(s.z.data());
      outside += s.box_excess > 0;
      worst = std::max(worst, s.box_excess);
    }
    if (outside > 0)
      std::fprintf(stderr,
                   "resolve: warning: %lld of %zu start codes lie outside the model's latent box (up to "
                   "%.3g box widths beyond it), where the detector was not trained; its answers there "
                   "are extrapolations (each result is still certified by the exact detector)\n",
                   outside, starts.size(), worst);
  }
  if (dets.size() == 1) {
    const nlohmann::ordered_json sum = resolve_all(c, space, *exact, dets[0], starts, c.out, draws);
    if (c.json) std::printf("%s\n", json_text(sum).c_str());
    else {
      print_summary(sum, c.out);
      if (c.input_files.size() == 1)
        std::printf("  embedding error of %s: %.4g (RMS vertex distance, mesh units)\n",
                    c.input_files[0].c_str(), sum["embedding_rms"].get<double>());
      else if (!c.input_files.empty())
        std::printf("  embedding error of the %zu inputs: largest %.4g, mean %.4g (RMS vertex distance, mesh units)\n",
                    c.input_files.size(), sum["embedding_rms"].get<double>(), sum["embedding_rms_mean"].get<double>());
    }
    return;
  }
  // Several detectors: the same starts, one folder each (DIR/<detector file stem>), and
  // DIR/summary.json with every summary.
  nlohmann::ordered_json all = {{"poses", starts.size()}};
  if (c.random > 0) {
    all["seed"] = c.seed;
    all["draws"] = draws;
  }
  all["detectors"] = nlohmann::ordered_json::array();
  {
    // An earlier run in DIR itself (one detector, or several): its files go first.
    remove_earlier_run(c.out, run_inputs(c));
    // Until the real summary replaces it, DIR/summary.json names this run's detector folders,
    // so that a rerun after a kill finds them (their poses.pending.json lists the meshes).
    nlohmann::ordered_json pending = {{"pending", true}, {"detectors", nlohmann::ordered_json::array()}};
    for (const LoadedDetector& d : dets) pending["detectors"].push_back({{"dir", d.label}});
    write_json((fs::path(c.out) / "summary.json").string(), pending);
  }
  for (const LoadedDetector& d : dets) {
    const std::string dir = (fs::path(c.out) / d.label).string();
    nlohmann::ordered_json sum = resolve_all(c, space, *exact, d, starts, dir, draws);
    if (!c.json) print_summary(sum, dir);
    sum["dir"] = d.label;
    all["detectors"].push_back(sum);
  }
  write_json((fs::path(c.out) / "summary.json").string(), all);
  if (c.json) std::printf("%s\n", json_text(all).c_str());
}

}  // namespace

void register_response(CLI::App& app) {
  auto c = std::make_shared<ResolveCli>();
  CLI::App* r = app.add_subcommand(
      "resolve",
      "collision response: move penetrating poses to the nearest code the learned detector "
      "calls collision-free, then certify the result with the exact detector");
  r->add_option("--model", c->model, "model folder from train-embedding")->required();
  r->add_option("--detector", c->detectors,
                "detector file from train-detector; repeat it to compare detectors on the same "
                "starts (DIR/<file stem>/ each, DIR/summary.json with every summary)")
      ->required();
  r->add_option("--input", c->inputs,
                "meshes of the model's topology (OBJ/PLY/OFF), or folders of them (every mesh file, natural "
                "order): each is resolved; ids (DIR/<id>_in.obj, _out.obj) are the file stems, longer names "
                "where stems clash");
  r->add_option("--latent", c->latent,
                "a text file of codes, one per line (latent_dim numbers, spaces or commas; '#' "
                "comments)");
  r->add_option("--random", c->random,
                "resolve N random box codes that the classifier calls colliding and that collide")
      ->check(cli::positive_integer(LLONG_MAX));
  r->add_option("--seed", c->seed, "seed of the random codes")->capture_default_str()->check(cli::seed_value());
  r->add_option("--max-draws", c->max_draws, "box samples to try for --random (default 1000 N)")
      ->check(cli::positive_integer(LLONG_MAX));
  r->add_option("--out", c->out, "output folder")->required();
  const CLI::Validator open_unit =
      cli::number_in(DBL_TRUE_MIN, std::nextafter(1.0, 0.0), "a number in (0, 1)", "(0 - 1)");
  r->add_option("--threshold", c->opt.threshold, "classifier bound of the first round")
      ->capture_default_str()
      ->check(open_unit);
  r->add_option("--min-threshold", c->opt.min_threshold,
                "bound the rounds tighten towards (at most --threshold)")
      ->capture_default_str()
      ->check(open_unit);
  r->add_option("--rounds", c->opt.max_rounds, "solves at most (one exact check after each)")
      ->capture_default_str()
      ->check(cli::positive_integer());
  r->add_option("--max-iterations", c->opt.max_iterations, "classifier evaluations per round")
      ->capture_default_str()
      ->check(cli::positive_integer());
  r->add_option("--algorithm", c->algorithm, "slsqp | auglag (NLopt)")->capture_default_str();
  r->add_option("--metric", c->metric,
                "distance the rounds minimise: latent (||Z - Z*||^2, the paper's) | mesh (the "
                "decoded mesh's squared displacement to first order; latent_dim extra decodes "
                "per pose)")
      ->capture_default_str();
  r->add_option("--threads", c->threads, "libtorch threads")->capture_default_str()->check(cli::positive_integer(1024));
  r->add_option("--unit-mm", c->unit_mm,
                "millimetres per mesh unit, for drift_mm (1000: metres, as SCAPE and samba; the "
                "built-in body is in decimetres: 100)")
      ->capture_default_str()
      ->check(cli::positive_number());
  r->add_flag("--json", c->json, "print the summary as one JSON object");
  r->add_flag("--keep-detail", c->keep_detail,
              "with --input: the answer is the input moved by the response's displacement (input + "
              "decode(Z) - decode(Z*)), so the input keeps its own geometry (not its decode's, which is the "
              "embedding error away). Two responses, the one moving the input less kept (about twice the "
              "time): the residual one certifies decode(Z) + (input - decode(Z*)) itself (all detail kept, "
              "poses.json \"by_residual\": true); the plain one, where input + decode(Z) - decode(Z*) still "
              "collides, lets the colliding faces' vertices fall back to the decoded answer, blended over 4 "
              "rings, rechecked up to --detail-rechecks times (\"detail\": the share of the input's detail "
              "kept, 0..1). _in.obj is then the input itself, and drift_mm, energy_before and pairs_before "
              "are the input's");
  r->add_flag("--sequence", c->sequence,
              "with --input or --latent (not --random): the inputs are the frames of one animation, in "
              "order (a folder's meshes in natural order, several --input as given, --latent lines top to "
              "bottom). A colliding frame's exact fallback heads for the previous frame's answer code "
              "instead of the reference pose's, when that code's decoded mesh (+ the residual with "
              "--keep-detail) is exactly free (one check; else the reference anchor, as for the first "
              "frame; poses.json \"given_anchor\"), so consecutive answers stay together. summary.json "
              "\"sequence\", in mm, with C = out - in per frame (the meshes written): correction_jump_mm "
              "(mean over frames of the mean vertex |C_t - C_t-1|; _median, _max, correction_jump_max_id), "
              "acceleration_in_mm / _out_mm (mean vertex |X_t+1 - 2 X_t + X_t-1|), given_anchor_rate; "
              "fig_sequence.svg plots |C| and its change per frame. Then the corrections are smoothed over "
              "the frames (--smooth, on by default)");
  CLI::Option* smooth = r->add_option("--smooth", c->smooth,
                "with --sequence (on by default): after the frames, filter the corrections C = out - in over time with a "
                "Gaussian window of SIGMA frames (3 SIGMA either side) and keep each frame's change only "
                "where the exact detector finds the answer free (the full change, else released around "
                "what collides (--smooth-release), else 1/2, else 1/4 of it, else none), --smooth-passes "
                "times. Every answer that was free stays free, "
                "an uncertified one is left as it is, and a free frame next to a corrected one may take "
                "part of its correction (it eases in before contact and out after it). Changed frames get "
                "a new _out.obj and drift_mm, poses.json \"smoothed\"; summary.json \"sequence\" figures "
                "are of the smoothed answers, \"sequence\".\"smooth\" has the figures before. Holds every "
                "frame's two meshes in memory. 0: off (the answers of the frames as they were resolved)")
      ->capture_default_str()
      ->check(cli::non_negative_number());
  r->add_option("--smooth-passes", c->smooth_passes, "with --smooth: filter passes")
      ->capture_default_str()
      ->check(cli::integer_from_to(1, 100));
  r->add_option("--smooth-release", c->smooth_release,
                "with --smooth: where a frame's full change collides, release it around the faces that "
                "collide (they keep the frame's own correction, blended back over 4 rings of the mesh, as "
                "--keep-detail releases the detail; one check a round, at most this many rounds) before "
                "trying 1/2 and 1/4 of it (0: the shares alone)")
      ->capture_default_str()
      ->check(cli::integer_from_to(0, 60));
  r->add_option("--detail-rechecks", c->detail_rechecks,
                "with --keep-detail: release rounds of the plain answer (each releases the vertices "
                "around what still collides and checks again; none left: the decoded answer)")
      ->capture_default_str()
      ->check(cli::integer_from_to(0, 60));
  r->add_flag("--no-box", [c](std::int64_t) { c->opt.keep_in_box = false; },
              "let the code leave the latent box the detector was trained on (default: Z is "
              "bounded to the box, widened to contain Z*)");
  r->add_flag("--no-fallback", [c](std::int64_t) { c->opt.exact_fallback = false; },
              "no exact fallback: a pose the rounds do not certify is reported as failed "
              "(default: bisect towards the collision-free anchor code with the exact detector)");
  r->add_option("--fallback-steps", c->opt.fallback_steps, "exact checks of the fallback bisection")
      ->capture_default_str()
      ->check(cli::integer_from_to(1, 60));
  r->add_flag("--no-local-fallback", [c](std::int64_t) { c->opt.local_fallback = false; },
              "the fallback bisects the whole segment to the anchor (default: it first moves "
              "only the latent blocks of the domains that still collide, one domain at a time, "
              "and bisects towards the first such point that is exactly free)");
  r->add_flag("--no-push-fallback", [c](std::int64_t) { c->opt.push_fallback = false; },
              "only the anchor's fallback (default: also follow the exact collisions' separating "
              "displacement from the rounds' point, through the decoder's Jacobian, and keep "
              "whichever answer moves the mesh less)");
  r->add_flag("--no-refine", [c](std::int64_t) { c->opt.exact_refine = false; },
              "keep the certified point as found (default: bisect back towards the start with "
              "the exact detector, to the free point nearest it on that segment)");
  r->add_option("--refine-steps", c->opt.refine_steps, "exact checks of the refinement")
      ->capture_default_str()
      ->check(cli::integer_from_to(1, 60));
  r->callback([c, smooth] {
    c->smooth_given = smooth->count() > 0;
    run_resolve(*c);
  });
}

}  // namespace lcol::cli
