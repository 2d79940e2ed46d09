// Collision response:
//   lcollision resolve --model MODEL_DIR --detector DETECTOR (--input MESH | --random N --seed S)
//                      --out DIR [--json] [--threshold 0.5] [--min-threshold 0.05] [--rounds 5]
//                      [--max-iterations 200] [--algorithm slsqp|auglag] [--threads 1]
// Writes DIR/<id>_in.obj (the decoded start code Z*), DIR/<id>_out.obj (the response),
// DIR/poses.json, DIR/summary.json and the paper's Figures 4 and 5 as SVG
// (DIR/fig4_iterations_time.svg, DIR/fig5_energy_change.svg).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "mesh/errors.h"
#include "mesh/io.h"
#include "nn/detector.h"
#include "nn/pose_space.h"
#include "progress.h"
#include "report/plots.h"
#include "response/exact.h"
#include "response/resolve.h"

namespace fs = std::filesystem;

namespace lcol::cli {
namespace {

struct ResolveCli {
  std::string model, detector, input, out, algorithm = "slsqp";
  long long random = 0, max_draws = 0;
  unsigned long long seed = 0;
  ResolveOptions opt;
  int threads = 1;
  bool json = false;
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Mean vertex displacement (mesh units).
double mean_displacement(const Vertices& a, const Vertices& b) {
  return (a - b).rowwise().norm().mean();
}

void write_json(const std::string& path, const nlohmann::ordered_json& js) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    if (!f) throw IoError(tmp, "cannot write");
    f << js.dump(1) << "\n";
    if (!f) throw IoError(tmp, "write failed");
  }
  fs::rename(tmp, path);
}

void run_resolve(ResolveCli c) {
  if (c.input.empty() == (c.random <= 0))
    throw InvalidArgument("resolve: give either --input MESH or --random N (N >= 1)");
  c.opt.algorithm = parse_resolve_algorithm(c.algorithm);
  set_detector_threads(c.threads);
  const PoseSpace space = PoseSpace::load(c.model);
  const CollisionDetectorNet net = CollisionDetectorNet::load(c.detector, space.latent_dim(),
                                                              space.embedding().z0());
  const auto exact = make_exact_detector(space.faces(), space.reference());
  const int L = space.latent_dim();

  struct Start {
    std::string id;
    Eigen::VectorXf z;
    double embedding_rms = -1;  // --input only
  };
  std::vector<Start> starts;
  long long draws = 0;
  if (!c.input.empty()) {
    const TriMesh m = read_mesh(c.input);
    if (m.V.rows() != space.reference().rows() || m.F.rows() != space.faces().rows() ||
        m.F != space.faces())
      throw TopologyError(c.input + ": " + std::to_string(m.V.rows()) + " vertices / " +
                          std::to_string(m.F.rows()) + " faces, not the model's topology (" +
                          std::to_string(space.reference().rows()) + " / " +
                          std::to_string(space.faces().rows()) + ")");
    const MatrixXfR Z = space.encode({m.V});
    Start s;
    s.id = fs::path(c.input).stem().string();
    s.z = Z.row(0).transpose();
    // The decoder places the centroid at the reference's: compare up to that translation.
    Vertices back = space.decode_one(Z.row(0).data());
    back.rowwise() += (m.V.colwise().mean() - back.colwise().mean());
    s.embedding_rms = std::sqrt((back - m.V).rowwise().squaredNorm().mean());
    starts.push_back(std::move(s));
  } else {
    // The paper's protocol: random codes of the 1.2x box that the classifier calls colliding
    // and that truly collide.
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
      if (!(net.probability(Z.row(0).data()) >= 0.5)) continue;
      if (!exact_check(*exact, space.decode_one(Z.row(0).data())).colliding) continue;
      starts.push_back({std::to_string(i), Z.row(0).transpose(), -1});
      prog.add();
      prog.draw();
    }
  }

  fs::create_directories(c.out);
  nlohmann::ordered_json poses = nlohmann::ordered_json::array();
  std::vector<double> iters, ms, drift, decrease, change;
  long long solved = 0, certified = 0, classified = 0;
  Progress prog("resolve", (long long)starts.size(), "poses");
  for (const Start& s : starts) {
    const ResolveResult r = resolve(space, net, *exact, s.z.data(), c.opt);
    write_obj((fs::path(c.out) / (s.id + "_in.obj")).string(), r.mesh_before, space.faces());
    write_obj((fs::path(c.out) / (s.id + "_out.obj")).string(), r.mesh_after, space.faces());
    const double drift_mm = 1000 * mean_displacement(r.mesh_before, r.mesh_after);
    nlohmann::ordered_json p = {{"id", s.id},
                                {"certified", r.certified},
                                {"solver_success", r.solver_success},
                                {"classifier_success", r.classifier_success},
                                {"solver_status", r.solver_status},
                                {"iterations", r.iterations},
                                {"ms", r.milliseconds},
                                {"rounds", r.rounds},
                                {"threshold", r.threshold},
                                {"probability_before", net.probability(s.z.data())},
                                {"probability_after", r.constraint},
                                {"distance", r.distance},
                                {"energy_before", r.energy_before},
                                {"energy_after", r.energy_after},
                                {"pairs_before", r.pairs_before},
                                {"pairs_after", r.pairs_after},
                                {"drift_mm", drift_mm}};
    if (s.embedding_rms >= 0) p["embedding_rms"] = s.embedding_rms;
    poses.push_back(p);
    solved += r.solver_success;
    certified += r.certified;
    classified += r.classifier_success;
    iters.push_back(r.iterations);
    ms.push_back(r.milliseconds);
    drift.push_back(drift_mm);
    if (r.energy_before > 0) {
      decrease.push_back((r.energy_before - r.energy_after) / r.energy_before);
      change.push_back((r.energy_after - r.energy_before) / r.energy_before);
    }
    prog.add();
    prog.draw();
  }
  prog.finish();
  const double n = double(starts.size());
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / double(v.size());
  };
  nlohmann::ordered_json sum = {
      {"poses", starts.size()},
      {"solver_success_rate", solved / n},
      {"certified_rate", certified / n},
      {"classifier_success_rate", classified / n},
      {"energy_decrease", mean(decrease)},
      // The mean is dominated by the few uncertified poses whose energy grew; the median is
      // the typical pose.
      {"energy_decrease_median", median(decrease)},
      {"drift_mm", mean(drift)},
      {"drift_mm_median", median(drift)},
      {"median_iterations", median(iters)},
      {"median_ms", median(ms)},
      {"mean_iterations", mean(iters)},
      {"mean_ms", mean(ms)},
      {"threshold", c.opt.threshold},
      {"min_threshold", c.opt.min_threshold},
      {"max_rounds", c.opt.max_rounds},
      {"algorithm", to_string(c.opt.algorithm)},
      {"keep_in_box", c.opt.keep_in_box},
      {"activation", to_string(net.activation())},
      {"latent_dim", L}};
  if (!c.input.empty()) sum["embedding_rms"] = poses[0]["embedding_rms"];
  else {
    sum["seed"] = c.seed;
    sum["draws"] = draws;
  }
  write_json((fs::path(c.out) / "poses.json").string(), poses);
  write_json((fs::path(c.out) / "summary.json").string(), sum);
  // The paper's Figures 4 and 5: iterations x time per solve, relative energy change.
  if (!iters.empty()) {
    const double imax = *std::max_element(iters.begin(), iters.end());
    const double tmax = *std::max_element(ms.begin(), ms.end());
    write_text_atomic((fs::path(c.out) / "fig4_iterations_time.svg").string(),
                      histogram2d_svg(Histogram2D::of(iters, ms, 20, 20, 0, std::max(1.0, imax),
                                                      0, std::max(1e-3, tmax)),
                                      "Iterations and time per solve (" +
                                          std::to_string(iters.size()) + " poses)",
                                      "iterations (classifier evaluations)", "time (ms)"));
    write_text_atomic((fs::path(c.out) / "fig5_energy_change.svg").string(),
                      histogram_svg(Histogram::of(change, 20, -1, 0.5),
                                    "Relative change of the penetration energy (" +
                                        std::to_string(change.size()) + " colliding poses)",
                                    "(E_after - E_before) / E_before"));
  }
  if (c.json) {
    std::printf("%s\n", sum.dump().c_str());
  } else {
    std::printf("resolved %zu poses into %s: certified %.1f%%, solver success %.1f%%, energy "
                "decrease %.1f%%, drift %.3g mm, median %.0f iterations, %.3g ms\n",
                starts.size(), c.out.c_str(), 100 * certified / n, 100 * solved / n,
                100 * mean(decrease), mean(drift), median(iters), median(ms));
    if (!c.input.empty())
      std::printf("  embedding error of %s: %.4g (RMS vertex distance, mesh units)\n",
                  c.input.c_str(), poses[0]["embedding_rms"].get<double>());
  }
}

}  // namespace

void register_response(CLI::App& app) {
  auto c = std::make_shared<ResolveCli>();
  CLI::App* r = app.add_subcommand(
      "resolve",
      "collision response: move penetrating poses to the nearest code the learned detector "
      "calls collision-free, then certify the result with the exact detector");
  r->add_option("--model", c->model, "model folder from train-embedding")->required();
  r->add_option("--detector", c->detector, "detector file from train-detector")->required();
  r->add_option("--input", c->input, "a mesh of the model's topology (OBJ/PLY/OFF)");
  r->add_option("--random", c->random,
                "resolve N random box codes that the classifier calls colliding and that collide");
  r->add_option("--seed", c->seed, "seed of the random codes")->capture_default_str();
  r->add_option("--max-draws", c->max_draws, "box samples to try for --random (default 1000 N)");
  r->add_option("--out", c->out, "output folder")->required();
  r->add_option("--threshold", c->opt.threshold, "classifier bound of the first round")
      ->capture_default_str();
  r->add_option("--min-threshold", c->opt.min_threshold, "bound the rounds tighten towards")
      ->capture_default_str();
  r->add_option("--rounds", c->opt.max_rounds, "solves at most (one exact check after each)")
      ->capture_default_str();
  r->add_option("--max-iterations", c->opt.max_iterations, "classifier evaluations per round")
      ->capture_default_str();
  r->add_option("--algorithm", c->algorithm, "slsqp | auglag (NLopt)")->capture_default_str();
  r->add_option("--threads", c->threads, "libtorch threads")->capture_default_str();
  r->add_flag("--json", c->json, "print the summary as one JSON object");
  r->add_flag("--no-box", [c](std::int64_t) { c->opt.keep_in_box = false; },
              "let the code leave the latent box the detector was trained on (default: Z is "
              "bounded to the box, widened to contain Z*)");
  r->callback([c] { run_resolve(*c); });
}

}  // namespace lcol::cli
