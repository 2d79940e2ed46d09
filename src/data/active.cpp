// Active learning of the collision boundary (see active.h).
#include "data/active.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>

#include "collision/clearance.h"
#include "data/samples.h"
#include "mesh/atomic_file.h"
#include "mesh/errors.h"
#include "mesh/input_file.h"
#include "nn/pose_space.h"
#include "response/resolve.h"

namespace lcol {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

constexpr const char* kStateFormat = "lcollision-active-1";

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The candidate codes of round r >= 1: their own seed, never the run's seed itself (whose
// codes 0..N0-1 are the initial set).
std::uint64_t candidate_seed(std::uint64_t seed, int round) {
  std::uint64_t x = seed ^ (0x9E3779B97F4A7C15ull * std::uint64_t(round));
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 27;
  return x == seed ? x + 1 : x;
}

// JSON has no infinity: an infinite band end is written as null and read back as +infinity.
json band_end(double x) { return std::isfinite(x) ? json(x) : json(); }
double band_end(const json& js) {
  return js.is_null() ? std::numeric_limits<double>::infinity() : js.get<double>();
}

void write_json_atomic(const std::string& path, const json& js) { write_file_atomic(path, js.dump(1) + "\n"); }

std::string widths(const std::vector<int>& v) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : ",") + std::to_string(x);
  return s;
}

// Everything that determines the run's labels and detectors (not threads, not test_data).
json arguments_json(const ActiveOptions& o, const std::string& fingerprint,
                    const std::string& samples, std::int64_t start_rows) {
  const DetectorNetOptions& d = o.det;
  json js = {{"model_fingerprint", fingerprint},
          {"budget", o.budget},
          {"rounds", o.rounds},
          {"seed", o.seed},
          {"initial", o.initial},
          {"start_data", o.start_data},
          {"start_rows", start_rows},
          {"candidates", o.candidates},
          {"strategy", o.strategy},
          {"ensemble", o.strategy == "ensemble" ? o.ensemble : 0},
          {"uniform_share", o.uniform_share},
          {"round_epochs", o.round_epochs},
          {"samples", samples},
          {"variant", to_string(d.variant)},
          {"activation", to_string(d.activation)},
          {"cse_hidden", widths(d.cse_hidden)},
          {"cp_hidden", widths(d.cp_hidden)},
          {"classifier_hidden", widths(d.classifier_hidden)},
          {"epochs", d.epochs},
          {"batch", d.batch},
          {"lr", d.lr},
          {"train_fraction", d.train_fraction},
          {"w_pd", d.w_pd},
          {"w_rank", d.w_rank},
          {"w_entropy", d.w_entropy},
          {"total_abs", d.total_abs},
          {"det_seed", d.seed},
          {"teacher", d.teacher},
          {"distill", d.teacher.empty() ? 0.0 : d.distill}};
  // Recorded only when not the paper's recipe (states of earlier runs stay resumable).
  if (d.lr_final != 1) js["lr_final"] = d.lr_final;
  if (o.defer_confidence != 0) js["defer_confidence"] = o.defer_confidence;  // it chose each round's band
  if (d.weight_decay != 0) js["weight_decay"] = d.weight_decay;
  if (d.w_clear != 0) js["w_clear"] = d.w_clear;
  if (d.w_contact != 0) {
    js["w_contact"] = d.w_contact;
    js["contact_regions"] = o.contact_regions;
  }
  if (d.pd_target != PdTarget::Energy) js["pd_target"] = to_string(d.pd_target);
  if (o.calibration != 0) js["calibration"] = o.calibration;
  if (o.pretrain.codes > 0)
    js["pretrain"] = {{"codes", o.pretrain.codes}, {"seed", o.pretrain.seed}, {"regions", o.pretrain.regions},
                      {"keys", o.pretrain.keys}, {"epochs", d.pretrain_epochs}, {"batch", d.pretrain_batch}};
  return js;
}

json evaluation_json(const DetectorEvaluation& e) {
  const auto& c = e.confusion;
  return {{"samples", e.samples},
          {"classify", e.classify},
          {"fp_rate", e.fp_rate},
          {"fn_rate", e.fn_rate},
          {"collision_share", e.collision_share},
          {"confusion", {{c[0][0], c[0][1]}, {c[1][0], c[1][1]}}},
          {"auc", e.auc},
          {"fn_target", e.fn_target},
          {"fn_target_threshold", e.fn_target_threshold},
          {"fn_target_fp_rate", e.fn_target_fp_rate},
          // Share of the test codes the cascade hands to the exact detector for 97% accuracy
          // and fn <= fn_target (evaluate's defer band; recorded since session 7), and the
          // band itself with its figures (since session 9).
          {"defer_share", e.defer_share},
          {"defer_confidence", e.defer_confidence},  // since session 14
          {"defer_lo", band_end(e.defer_lo)},
          {"defer_hi", band_end(e.defer_hi)},
          {"defer_classify", e.defer_classify},
          {"defer_fp_rate", e.defer_fp_rate},
          {"defer_fn_rate", e.defer_fn_rate},
          // A band chosen elsewhere (the calibration set's) applied to these samples.
          {"defer_applied", e.defer_applied ? json{{"lo", band_end(e.defer_applied->lo)},
                                                   {"hi", band_end(e.defer_applied->hi)},
                                                   {"samples", e.defer_applied->samples},
                                                   {"deferred", e.defer_applied->deferred},
                                                   {"fp", e.defer_applied->fp},
                                                   {"fn", e.defer_applied->fn},
                                                   {"colliding", e.defer_applied->colliding},
                                                   {"share", e.defer_applied->share},
                                                   {"classify", e.defer_applied->classify},
                                                   {"fp_rate", e.defer_applied->fp_rate},
                                                   {"fn_rate", e.defer_applied->fn_rate}}
                                            : json()}};
}

json round_json(const ActiveRound& r) {
  json js = {{"round", r.round},
             {"labels", r.labels},
             {"labels_used", r.labels_used},
             {"candidates", r.candidates},
             {"reused", r.reused},
             {"chosen_uncertainty", r.chosen_uncertainty},
             {"candidate_uncertainty", r.candidate_uncertainty},
             {"chosen_accuracy", r.chosen_accuracy},
             {"colliding_share", r.colliding_share},
             {"validation_classify", r.validation_classify},
             {"test", r.tested ? evaluation_json(r.test) : json()},
             {"calibration", r.calibrated ? evaluation_json(r.calibration) : json()},
             {"select_seconds", r.select_seconds},
             {"label_seconds", r.label_seconds},
             {"train_seconds", r.train_seconds},
             {"seconds", r.seconds},
             {"total_seconds", r.total_seconds}};
  return js;
}

}  // namespace

std::string active_round_json(const ActiveRound& round) { return round_json(round).dump(); }

namespace {

DetectorEvaluation evaluation_from_json(const json& t) {
  DetectorEvaluation e;
  e.samples = t.at("samples").get<std::int64_t>();
  e.classify = t.at("classify").get<double>();
  // null: undefined (one class only); some keys are absent in older states.
  auto number_of = [](const json& j, const char* key, double fallback) {
    return j.contains(key) && !j.at(key).is_null() ? j.at(key).get<double>() : fallback;
  };
  auto number = [&](const char* key, double fallback) { return number_of(t, key, fallback); };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  e.fp_rate = number("fp_rate", nan);
  e.fn_rate = number("fn_rate", nan);
  e.collision_share = t.at("collision_share").get<double>();
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) e.confusion[a][b] = t.at("confusion").at(a).at(b).get<std::int64_t>();
  e.auc = number("auc", nan);
  e.fn_target = number("fn_target", e.fn_target);
  e.fn_target_threshold = number("fn_target_threshold", nan);
  e.fn_target_fp_rate = number("fn_target_fp_rate", nan);
  e.defer_share = number("defer_share", nan);
  e.defer_confidence = number("defer_confidence", 0);
  // Since session 9.
  if (t.contains("defer_lo")) {
    e.defer_lo = band_end(t.at("defer_lo"));
    e.defer_hi = band_end(t.at("defer_hi"));
    e.defer_classify = number("defer_classify", nan);
    e.defer_fp_rate = number("defer_fp_rate", nan);
    e.defer_fn_rate = number("defer_fn_rate", nan);
  }
  if (t.contains("defer_applied") && !t.at("defer_applied").is_null()) {
    const json& a = t.at("defer_applied");
    DeferralOutcome o;
    o.lo = band_end(a.at("lo"));
    o.hi = band_end(a.at("hi"));
    o.samples = a.at("samples").get<std::int64_t>();
    o.deferred = a.at("deferred").get<std::int64_t>();
    o.fp = a.at("fp").get<std::int64_t>();
    o.fn = a.at("fn").get<std::int64_t>();
    o.colliding = a.at("colliding").get<std::int64_t>();
    o.share = a.at("share").get<double>();
    o.classify = a.at("classify").get<double>();
    o.fp_rate = number_of(a, "fp_rate", nan);
    o.fn_rate = number_of(a, "fn_rate", nan);
    e.defer_applied = o;
  }
  return e;
}

ActiveRound round_from_json(const json& js) {
  ActiveRound r;
  r.round = js.at("round").get<int>();
  r.labels = js.at("labels").get<std::int64_t>();
  r.labels_used = js.at("labels_used").get<std::int64_t>();
  r.candidates = js.at("candidates").get<std::int64_t>();
  r.reused = js.at("reused").get<std::int64_t>();
  r.chosen_uncertainty = js.at("chosen_uncertainty").get<double>();
  r.candidate_uncertainty = js.at("candidate_uncertainty").get<double>();
  r.chosen_accuracy = js.at("chosen_accuracy").get<double>();
  r.colliding_share = js.at("colliding_share").get<double>();
  r.validation_classify = js.at("validation_classify").is_null() ? std::numeric_limits<double>::quiet_NaN()
                                                                  : js.at("validation_classify").get<double>();
  r.tested = !js.at("test").is_null();
  if (r.tested) r.test = evaluation_from_json(js.at("test"));
  // Recorded since session 9 (absent in older states).
  r.calibrated = js.contains("calibration") && !js.at("calibration").is_null();
  if (r.calibrated) r.calibration = evaluation_from_json(js.at("calibration"));
  r.select_seconds = js.at("select_seconds").get<double>();
  r.label_seconds = js.at("label_seconds").get<double>();
  r.train_seconds = js.at("train_seconds").get<double>();
  r.seconds = js.at("seconds").get<double>();
  r.total_seconds = js.at("total_seconds").get<double>();
  return r;
}

LabelledSamples take_rows(const LabelledSamples& s, std::int64_t begin, std::int64_t n) {
  LabelledSamples r;
  r.zall = s.zall.middleRows(begin, n);
  r.domain_energy = s.domain_energy.middleRows(begin, n);
  r.energy = s.energy.segment(begin, n);
  r.pairs = s.pairs.segment(begin, n);
  r.colliding = s.colliding.segment(begin, n);
  if (s.clearance.size() > 0) r.clearance = s.clearance.segment(begin, n);
  r.contact_regions = s.contact_regions;
  if (s.contacts.rows() > 0) r.contacts = s.contacts.middleRows(begin, n);
  return r;
}

// The n lowest scores (ties by index), then `uniform` more drawn at random from the rest.
std::vector<std::int64_t> pick(const Eigen::VectorXd& score, std::int64_t n, std::int64_t uniform,
                               std::uint64_t seed) {
  const std::int64_t C = score.size();
  std::vector<std::int64_t> idx(static_cast<size_t>(C));
  std::iota(idx.begin(), idx.end(), std::int64_t(0));
  std::stable_sort(idx.begin(), idx.end(), [&](std::int64_t a, std::int64_t b) { return score[a] < score[b]; });
  std::vector<std::int64_t> chosen(idx.begin(), idx.begin() + n);
  std::vector<std::int64_t> rest(idx.begin() + n, idx.end());
  std::sort(rest.begin(), rest.end());
  std::mt19937_64 g(seed);
  for (std::int64_t k = 0; k < uniform && !rest.empty(); ++k) {
    const size_t j = size_t(g() % rest.size());
    chosen.push_back(rest[j]);
    rest.erase(rest.begin() + std::ptrdiff_t(j));
  }
  return chosen;
}

}  // namespace

std::uint64_t calibration_seed(std::uint64_t seed) { return candidate_seed(seed, 0); }

std::vector<std::int64_t> active_schedule(std::int64_t budget, int rounds, std::int64_t initial) {
  if (budget <= 0) throw InvalidArgument("active: --budget must be positive");
  if (rounds < 0) throw InvalidArgument("active: --rounds must be >= 0");
  const std::int64_t n0 = initial > 0 ? initial : budget / (rounds + 1);
  if (n0 < 2) throw InvalidArgument("active: the initial set needs at least 2 labels");
  if (n0 > budget)
    throw InvalidArgument("active: the initial set (" + std::to_string(n0) + " labels) exceeds --budget " +
                          std::to_string(budget));
  std::vector<std::int64_t> s = {n0};
  const std::int64_t rest = budget - n0;
  for (int r = 1; r <= rounds; ++r) s.push_back(rest / rounds + (r <= rest % rounds ? 1 : 0));
  // A round of no labels would have nothing to choose (and no candidates to score).
  if (rounds > 0 && s.back() == 0)
    throw InvalidArgument("active: a training budget of " + std::to_string(budget) + " leaves " + std::to_string(rest) +
                          " labels after the initial set of " + std::to_string(n0) + ", too few for " +
                          std::to_string(rounds) + " rounds (lower --rounds or the initial set, or raise --budget)");
  return s;
}

ActiveSummary active_learning(const std::string& model_dir, const std::string& out,
                              const ActiveOptions& o) {
  const auto t_call = Clock::now();
  if (o.strategy != "uncertainty" && o.strategy != "ensemble" && o.strategy != "boundary")
    throw InvalidArgument("active: unknown strategy '" + o.strategy + "' (uncertainty, ensemble, boundary)");
  error_budget(0, 0.0, o.defer_confidence);  // refuses a level neither 0 nor in [0.5, 1), before any labelling
  if (o.strategy == "ensemble" && o.ensemble < 2)
    throw InvalidArgument("active: --ensemble needs at least 2 members");
  if (!(o.uniform_share >= 0 && o.uniform_share <= 1))
    throw InvalidArgument("active: --uniform-share must be in [0, 1]");
  if (o.calibration < 0 || (o.budget > 0 && o.calibration >= o.budget))
    throw InvalidArgument("active: --calibration must be in [0, --budget) (got " + std::to_string(o.calibration) +
                          " of a budget of " + std::to_string(o.budget) + ")");
  if (o.block <= 0) throw InvalidArgument("active: --block must be positive");
  if (!o.det.init.empty()) throw InvalidArgument("active: warm starts are managed by the run (no init)");
  if (out.empty()) throw InvalidArgument("active: --out is required");

  std::error_code ec;
  for (const std::string* f : {&out, &o.samples_out}) {
    if (f->empty()) continue;
    const fs::path parent = fs::path(*f).parent_path();
    if (!parent.empty()) fs::create_directories(parent, ec);
  }
  ModelFingerprint model_fp;
  const PoseSpace space = PoseSpace::load(model_dir, model_fp);
  const int L = space.latent_dim(), K = space.embedding().z0();
  const std::string samples_path = o.samples_out.empty() ? out + ".samples.h5" : o.samples_out;
  // A run resumed from before session 22 keeps the fingerprint its files record (the checks
  // below report a damaged or foreign file; this peek only picks the fingerprint).
  std::string fingerprint = model_fp.current;
  {
    std::error_code peek;
    if (fs::exists(samples_path, peek)) try {
        fingerprint = model_fp.kept_by(read_samples_info(samples_path).model_fingerprint);
      } catch (const std::exception&) {
      }
  }
  const std::string state_path = out + ".active.json", checkpoint = out + ".checkpoint";
  const std::string cal_path = out + ".calibration.h5";
  // The rounds share what the calibration set leaves of the budget.
  const std::int64_t ncal = o.calibration, train_budget = o.budget - ncal;
  auto round_file = [&](int r) { return out + ".round" + std::to_string(r) + ".pt"; };

  auto check_dims = [&](const std::string& path, const LabelledSamples& s) {
    const SamplesInfo in = read_samples_info(path);
    if (!model_fp.matches(in.model_fingerprint))
      throw InvalidArgument(path + ": written with another model (fingerprint " + in.model_fingerprint +
                            ", " + model_dir + " has " + model_fp.current + ")");
    if (s.zall.cols() != L || s.domain_energy.cols() != K)
      throw TopologyError(path + ": samples do not match the model's latent_dim/z0");
  };
  LabelledSamples start;
  std::int64_t initial = o.initial;
  if (!o.start_data.empty()) {
    start = read_samples(o.start_data);
    check_dims(o.start_data, start);
    if (o.initial > 0 && o.initial != start.size())
      throw InvalidArgument("active: --initial " + std::to_string(o.initial) + " and --data " +
                            o.start_data + " (" + std::to_string(start.size()) + " samples) disagree");
    initial = start.size();
  }
  // With the clearance head every label carries its clearance (the default options of
  // collision/clearance.h), and so must a start set.
  ClearanceOptions clearance{0, 0.12};
  ExtraLabels extra;  // the optional labels of every label_codes of the run
  if (o.det.w_clear > 0) {
    clearance = ClearanceOptions{};
    extra.clearance_points = clearance.points;
    extra.clearance_exclusion = clearance.exclusion;
    if (!o.start_data.empty()) {
      const SamplesInfo si = read_samples_info(o.start_data);
      if (start.clearance.size() != start.size() || si.clearance_points != clearance.points ||
          si.clearance_exclusion != clearance.exclusion)
        throw InvalidArgument("active: the clearance head needs --data labelled with augment --clearance "
                              "(default points and exclusion); " + o.start_data + " has " +
                              (si.clearance_points > 0 ? std::to_string(si.clearance_points) + " points, exclusion " +
                                                              std::to_string(si.clearance_exclusion)
                                                        : std::string("no clearance")));
    }
  }
  // With the contact head every label carries its contact types (o.contact_regions regions),
  // and so must a start set.
  if (o.det.w_contact > 0) {
    extra.contact_regions = o.contact_regions;
    if (o.contact_regions < 1 || o.contact_regions > int(space.reference().rows()))
      throw InvalidArgument("active: --contact-regions " + std::to_string(o.contact_regions) + ": expected 1.." +
                            std::to_string(space.reference().rows()) + " (the reference's vertices)");
    if (!o.start_data.empty()) {
      const SamplesInfo si = read_samples_info(o.start_data);
      if (start.contacts.rows() != start.size() || si.contact_regions != o.contact_regions)
        throw InvalidArgument("active: the contact head with --contact-regions " + std::to_string(o.contact_regions) +
                              " needs --data labelled with augment --contacts " + std::to_string(o.contact_regions) +
                              "; " + o.start_data + " has " +
                              (si.contact_regions > 0 ? std::to_string(si.contact_regions) + " contact regions"
                                                      : std::string("no contact types")));
    }
  }
  const std::vector<std::int64_t> schedule = active_schedule(train_budget, o.rounds, initial);
  std::vector<std::int64_t> cand_count(schedule.size(), 0);
  for (size_t r = 1; r < schedule.size(); ++r) {
    cand_count[r] = o.candidates > 0 ? o.candidates : 20 * schedule[r];
    if (cand_count[r] < schedule[r])
      throw InvalidArgument("active: round " + std::to_string(r) + " labels " + std::to_string(schedule[r]) +
                            " codes but --candidates is " + std::to_string(cand_count[r]));
  }
  LabelledSamples test;
  if (!o.test_data.empty()) {
    test = read_samples(o.test_data);
    check_dims(o.test_data, test);
  }

  // State of an earlier session.
  ActiveSummary sum;
  sum.budget = o.budget;
  sum.detector = out;
  sum.samples = samples_path;
  sum.state = state_path;
  if (ncal > 0) sum.calibration = cal_path;
  const json args = arguments_json(o, fingerprint, samples_path, o.start_data.empty() ? 0 : start.size());
  int rounds_done = 0;
  double seconds_before = 0;
  if (fs::exists(state_path, ec)) {
    json st;
    try {
      st = json::parse(read_input_file(state_path, "an active-learning state"));  // ordered: compared as written
      if (st.at("format").get<std::string>() != kStateFormat) throw ParseError(state_path, 0, "not an active-learning state");
    } catch (const json::exception& e) {
      throw ParseError(state_path, 0, std::string("damaged state: ") + e.what());
    }
    if (st.at("arguments") != args) {
      std::string what;
      for (auto it = args.begin(); it != args.end(); ++it)
        if (!st["arguments"].contains(it.key()) || st["arguments"][it.key()] != it.value()) {
          what = it.key() + " " + (st["arguments"].contains(it.key()) ? st["arguments"][it.key()].dump() : "none") +
                 " vs " + it.value().dump();
          break;
        }
      throw InvalidArgument(state_path + ": a run with other arguments (" + what +
                            " here); rerun with the same arguments to resume, or remove it and " +
                            samples_path + " to restart");
    }
    for (const json& r : st.at("rounds")) sum.rounds.push_back(round_from_json(r));
    rounds_done = int(sum.rounds.size());
    sum.labels_used = rounds_done > 0 ? sum.rounds.back().labels_used : 0;
    seconds_before = rounds_done > 0 ? sum.rounds.back().total_seconds : 0;
    if (rounds_done > 0 && !fs::exists(round_file(rounds_done - 1), ec))
      throw IoError(round_file(rounds_done - 1), "missing (the run's last finished detector)");
    if (o.on_round)
      for (const ActiveRound& r : sum.rounds) o.on_round(r);
  }
  // The latest detector is the last recorded round's (a kill after the state was written
  // may have left `out` missing or a round behind); loading it also checks the round's file.
  if (rounds_done > 0) CollisionDetectorNet::load(round_file(rounds_done - 1), L, K).save(out);
  if (rounds_done >= int(schedule.size())) {
    sum.complete = true;
    return sum;
  }
  // Training labels in the samples file so far (labels_used less the calibration set).
  std::int64_t trained = rounds_done > 0 ? sum.labels_used - ncal : 0;

  // The samples file: created at the budget's size, or checked and reused.
  if (fs::exists(samples_path, ec)) {
    const SamplesInfo in = read_samples_info(samples_path);
    if (in.source != kCodesSource || !model_fp.matches(in.model_fingerprint) || in.total != train_budget ||
        in.seed != o.seed)
      throw InvalidArgument(samples_path + ": exists but is not this run's samples file (source " +
                            in.source + ", seed " + std::to_string(in.seed) + ", capacity " +
                            std::to_string(in.total) + "); remove it to restart");
    if (in.done < trained)
      throw ParseError(samples_path, 0, "holds " + std::to_string(in.done) + " labels, the state " +
                                            std::to_string(trained));
  } else {
    if (rounds_done > 0) throw IoError(samples_path, "missing (the run's labels)");
    create_codes_file(samples_path, fingerprint, space, train_budget, o.seed, extra);
  }

  // The calibration set: labelled before round 0 (resuming a partly labelled file), held out.
  LabelledSamples cal;
  if (ncal > 0) {
    const std::uint64_t cseed = calibration_seed(o.seed);
    std::int64_t have = 0;
    if (fs::exists(cal_path, ec)) {
      const SamplesInfo in = read_samples_info(cal_path);
      if (in.source != kCodesSource || !model_fp.matches(in.model_fingerprint) || in.total != ncal ||
          in.seed != cseed)
        throw InvalidArgument(cal_path + ": exists but is not this run's calibration file (source " + in.source +
                              ", seed " + std::to_string(in.seed) + ", capacity " + std::to_string(in.total) +
                              "); remove it to restart");
      have = in.done;
    } else {
      if (rounds_done > 0) throw IoError(cal_path, "missing (the run's calibration labels)");
      create_codes_file(cal_path, fingerprint, space, ncal, cseed, extra);
    }
    const MatrixXfR Zc = space.box().sample(cseed, 0, ncal);
    if (have < ncal) {
      if (o.on_stage) o.on_stage(0, "calibration", ncal);
      for (std::int64_t k = 0; k < have; ++k)
        if (o.on_label) o.on_label();
      for (std::int64_t b = have; b < ncal; b += o.block) {
        const std::int64_t n = std::min(o.block, ncal - b);
        write_codes_rows(cal_path, b,
                         label_codes(space, Zc.middleRows(b, n), o.threads, o.on_label, extra));
      }
    }
    cal = read_samples(cal_path);
    if (cal.size() != ncal || cal.zall != Zc)
      throw ParseError(cal_path, 0, "does not hold the run's " + std::to_string(ncal) + " calibration codes");
    if (rounds_done == 0) sum.labels_used = ncal;
  }

  auto save_state = [&] {
    json rounds = json::array();
    for (const ActiveRound& r : sum.rounds) rounds.push_back(round_json(r));
    write_json_atomic(state_path, {{"format", kStateFormat},
                                   {"arguments", args},
                                   {"rounds_done", sum.rounds.size()},
                                   {"labels_used", sum.labels_used},
                                   {"budget", o.budget},
                                   {"complete", sum.rounds.size() == schedule.size()},
                                   {"detector", out},
                                   {"samples", samples_path},
                                   {"calibration_samples", ncal > 0 ? json(cal_path) : json()},
                                   {"last_round_detector", round_file(int(sum.rounds.size()) - 1)},
                                   {"rounds", rounds}});
  };

  set_detector_threads(std::max(1, o.det.threads));
  CollisionDetectorNet net;
  if (rounds_done > 0) net = CollisionDetectorNet::load(round_file(rounds_done - 1), L, K);
  const Eigen::VectorXf lo = space.box().lo, hi = space.box().hi;

  for (int r = rounds_done; r < int(schedule.size()); ++r) {
    const auto t_round = Clock::now();
    ActiveRound rr;
    rr.round = r;
    const std::int64_t need = schedule[size_t(r)];
    rr.labels = need;

    // 1. The codes to label.
    MatrixXfR chosen;
    LabelledSamples given;  // round 0 with --data: labels already known
    if (r == 0) {
      if (!o.start_data.empty()) {
        given = start;
        chosen = start.zall;
      } else {
        chosen = space.box().sample(o.seed, 0, need);
      }
    } else {
      const std::int64_t C = cand_count[size_t(r)];
      const MatrixXfR cand = space.box().sample(candidate_seed(o.seed, r), 0, C);
      rr.candidates = C;
      Eigen::VectorXf p = net.probabilities(cand);
      if (o.strategy == "ensemble") {
        // Members: warm starts of this detector with other seeds, on the labels so far; the
        // score is the uncertainty of their mean (disagreement pulls it towards 0.5).
        if (o.on_stage) o.on_stage(r, "ensemble", o.ensemble - 1);
        const LabelledSamples data = take_rows(read_samples(samples_path), 0, trained);
        Eigen::VectorXd mean = p.cast<double>();
        for (int m = 1; m < o.ensemble; ++m) {
          DetectorNetOptions d = o.det;
          d.init = round_file(r - 1);
          d.seed = o.det.seed + 1000003ull * std::uint64_t(m);
          d.epochs = std::max(1, (o.round_epochs >= 0 ? o.round_epochs : o.det.epochs) / 2);
          const CollisionDetectorNet member = CollisionDetectorNet::train(data, K, d);
          mean += member.probabilities(cand).cast<double>();
        }
        set_detector_threads(std::max(1, o.det.threads));
        p = (mean / double(o.ensemble)).cast<float>();
      }
      const Eigen::VectorXd unc = (p.cast<double>().array() - 0.5).abs().matrix();
      rr.candidate_uncertainty = unc.mean();
      const std::int64_t n_uniform = std::llround(o.uniform_share * double(need));
      const std::int64_t n_score = need - n_uniform;
      const Eigen::VectorXd& score = unc;
      std::vector<std::int64_t> pickidx =
          pick(score, n_score, n_uniform, candidate_seed(o.seed, r) ^ 0x5bd1e995ull);
      chosen.resize(need, L);
      std::vector<double> chosen_p(static_cast<size_t>(need), 0.0);
      std::int64_t row = 0;
      if (o.strategy == "boundary") {
        // Response endpoints of the candidates called colliding, in candidate order.
        const double diag = double((hi - lo).norm());
        std::vector<char> used(size_t(C), 0);
        // In chunks of the candidates still needed (one batched ray search per chunk).
        std::int64_t next = 0;
        while (next < C && row < n_score) {
          std::vector<std::int64_t> ids;
          for (; next < C && std::int64_t(ids.size()) < std::max<std::int64_t>(64, n_score - row); ++next)
            if (p[next] >= 0.5f) ids.push_back(next);
          if (ids.empty()) break;
          MatrixXfR starts(std::int64_t(ids.size()), L), ends;
          for (size_t k = 0; k < ids.size(); ++k) starts.row(std::int64_t(k)) = cand.row(ids[k]);
          const Eigen::VectorXd dist = gradient_ray_distances(net, starts, 0.5, diag, &ends);
          for (size_t k = 0; k < ids.size() && row < n_score; ++k) {
            if (!std::isfinite(dist[std::int64_t(k)])) continue;
            chosen.row(row) = ends.row(std::int64_t(k)).cwiseMax(lo.transpose()).cwiseMin(hi.transpose());
            used[size_t(ids[k])] = 1;
            ++row;
          }
        }
        // Too few colliding candidates: the uncertainty ranking fills up, then the uniform share.
        std::vector<std::int64_t> fill;
        for (std::int64_t i : pickidx)
          if (!used[size_t(i)]) fill.push_back(i);
        for (size_t k = 0; k < fill.size() && row < need; ++k) chosen.row(row++) = cand.row(fill[k]);
        const Eigen::VectorXf pc = net.probabilities(chosen);
        for (std::int64_t k = 0; k < need; ++k) chosen_p[size_t(k)] = pc[k];
      } else {
        for (std::int64_t i : pickidx) {
          chosen.row(row) = cand.row(i);
          chosen_p[size_t(row)] = p[i];
          ++row;
        }
      }
      double u = 0;
      for (double x : chosen_p) u += std::abs(x - 0.5);
      rr.chosen_uncertainty = u / double(need);
      rr.select_seconds = since(t_round);
      {
        // 2. Exact labels (reusing what an interrupted session already wrote).
        const auto t_label = Clock::now();
        if (o.on_stage) o.on_stage(r, "label", need);
        const LabelledSamples have = read_samples(samples_path);
        std::int64_t reuse = 0;
        while (reuse < need && trained + reuse < have.size() &&
               have.zall.row(trained + reuse) == chosen.row(reuse))
          ++reuse;
        rr.reused = reuse;
        for (std::int64_t k = 0; k < reuse; ++k)
          if (o.on_label) o.on_label();
        for (std::int64_t b = reuse; b < need; b += o.block) {
          const std::int64_t n = std::min(o.block, need - b);
          const LabelledSamples lab = label_codes(space, chosen.middleRows(b, n), o.threads, o.on_label, extra);
          write_codes_rows(samples_path, trained + b, lab);
        }
        rr.label_seconds = since(t_label);
        // How the previous detector did on the codes it chose (chosen_p: its probabilities).
        const LabelledSamples now = read_samples(samples_path);
        std::int64_t right = 0, coll = 0;
        for (std::int64_t k = 0; k < need; ++k) {
          const int y = now.colliding[trained + k] != 0;
          coll += y;
          right += (chosen_p[size_t(k)] >= 0.5) == bool(y);
        }
        rr.chosen_accuracy = double(right) / double(need);
        rr.colliding_share = double(coll) / double(need);
      }
    }
    if (r == 0) {
      const auto t_label = Clock::now();
      if (o.on_stage) o.on_stage(r, "label", need);
      const LabelledSamples have = read_samples(samples_path);
      std::int64_t reuse = 0;
      while (reuse < need && reuse < have.size() && have.zall.row(reuse) == chosen.row(reuse)) ++reuse;
      rr.reused = reuse;
      if (given.size() > 0) {
        if (reuse < need) write_codes_rows(samples_path, reuse, take_rows(given, reuse, need - reuse));
      } else {
        for (std::int64_t k = 0; k < reuse; ++k)
          if (o.on_label) o.on_label();
        for (std::int64_t b = reuse; b < need; b += o.block) {
          const std::int64_t n = std::min(o.block, need - b);
          write_codes_rows(samples_path, b,
                           label_codes(space, chosen.middleRows(b, n), o.threads, o.on_label, extra));
        }
      }
      rr.label_seconds = since(t_label);
      const LabelledSamples now = read_samples(samples_path);
      std::int64_t coll = 0;
      for (std::int64_t k = 0; k < need; ++k) coll += now.colliding[k] != 0;
      rr.colliding_share = double(coll) / double(need);
    }
    rr.labels_used = sum.labels_used + need;

    // 3. Training on every label so far (warm start after round 0).
    const auto t_train = Clock::now();
    const LabelledSamples all = read_samples(samples_path);
    if (all.size() < trained + need)
      throw ParseError(samples_path, 0, "holds fewer labels than written");
    const LabelledSamples data = all.size() == trained + need ? all : take_rows(all, 0, trained + need);
    DetectorNetOptions d = o.det;
    if (r > 0) {
      d.init = round_file(r - 1);
      d.epochs = o.round_epochs >= 0 ? o.round_epochs : o.det.epochs;
    } else if (o.pretrain.codes > 0) {
      if (o.on_stage) o.on_stage(r, "pretraining targets", o.pretrain.codes);
      PretrainingData pd = pretraining_data(space, o.pretrain, o.det.w_contact > 0 ? o.contact_regions : 32,
                                            o.threads, o.on_label);
      d.pretrain_codes = std::make_shared<const MatrixXfR>(std::move(pd.codes));
      d.pretrain_targets = std::make_shared<const MatrixXfR>(std::move(pd.targets));
    }
    if (o.on_stage) o.on_stage(r, "train", d.epochs + (d.pretrain_codes ? d.pretrain_epochs : 0));
    net = CollisionDetectorNet::train(data, K, d, checkpoint, o.on_epoch);
    rr.train_seconds = since(t_train);
    // No validation split (train_fraction 1): no figure.
    const std::optional<DetectorEvaluation> val = evaluate_validation(net, data);
    rr.validation_classify = val ? val->classify : std::numeric_limits<double>::quiet_NaN();
    if (ncal > 0) {
      rr.calibrated = true;
      EvaluateOptions co;
      co.defer_confidence = o.defer_confidence;
      rr.calibration = evaluate(net, cal, co);
    }
    if (test.size() > 0) {
      rr.tested = true;
      EvaluateOptions eo;
      if (rr.calibrated) eo.defer_band = std::array<double, 2>{rr.calibration.defer_lo, rr.calibration.defer_hi};
      rr.test = evaluate(net, test, eo);
    }
    rr.seconds = since(t_round);
    rr.total_seconds = seconds_before + since(t_call);

    // 4. Commit: the round's detector, the state, the latest detector; then clean up.
    // The checkpoint goes before the state records the round: a kill between the two then
    // retrains the round from its warm start (the same bytes), where a checkpoint left
    // beside a recorded round was refused by the next round's training as other data.
    net.set_model_fingerprint(fingerprint);
    net.save(round_file(r));
    fs::remove(checkpoint, ec);
    sum.rounds.push_back(rr);
    sum.labels_used = rr.labels_used;
    trained += need;
    save_state();
    net.save(out);
    if (r > 0) fs::remove(round_file(r - 1), ec);
    ++sum.rounds_run;
    if (o.on_round) o.on_round(rr);
  }
  sum.complete = true;
  return sum;
}

}  // namespace lcol
