// Stage-2 training data: `augment` (label latent samples with the exact detector, resumable,
// shardable), `merge` (shards into one file) and `decode` (stored samples back to meshes).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <thread>

#include <nlohmann/json.hpp>

#include "cli_checks.h"
#include "cli_io.h"
#include "commands.h"
#include "data/samples.h"
#include "mesh/errors.h"
#include "progress.h"

namespace lcol::cli {
namespace {

struct AugmentCli {
  std::string model, out, shard = "0/1";
  long long samples = 0, block = 256, vertex_energy = 0;
  unsigned long long seed = 0;
  int threads = 0;
  bool json = false, clearance = false;
  int clearance_points = 600;
  double clearance_exclusion = 0.12;
  int contacts = 0;  // R > 0: also the contact types
};

void parse_shard(const std::string& s, AugmentOptions& o) {
  const auto slash = s.find('/');
  try {
    if (slash == std::string::npos) throw std::invalid_argument(s);
    size_t p1 = 0, p2 = 0;
    o.shard_index = std::stoi(s.substr(0, slash), &p1);
    o.shard_count = std::stoi(s.substr(slash + 1), &p2);
    if (p1 != slash || p2 != s.size() - slash - 1) throw std::invalid_argument(s);
  } catch (const std::logic_error&) {
    throw InvalidArgument("--shard " + s + ": expected i/n, e.g. 0/4");
  }
}

void run_augment(const AugmentCli& c) {
  AugmentOptions o;
  o.samples = c.samples;
  o.seed = c.seed;
  o.block = c.block;
  o.vertex_energy = c.vertex_energy;
  if (c.clearance) o.clearance_points = c.clearance_points, o.clearance_exclusion = c.clearance_exclusion;
  o.contact_regions = c.contacts;
  o.threads = c.threads;
  parse_shard(c.shard, o);
  const std::int64_t rows = [&] {
    const std::int64_t M = o.samples, n = std::max(1, o.shard_count);
    auto cut = [&](std::int64_t i) { return (M / n) * i + (M % n) * i / n; };
    return cut(o.shard_index + 1) - cut(o.shard_index);
  }();
  // Rows a resumed run finds done are not part of the progress line (nor of its rate).
  std::int64_t already = 0;
  try {
    already = read_samples_info(c.out).done;
  } catch (const Error&) {  // absent or foreign: augment_samples reports it
  }
  Progress progress("augment", (long long)std::max<std::int64_t>(0, rows - already), "samples");
  o.on_sample = [&] { progress.add(); };
  AugmentSummary sum;
  std::exception_ptr error;
  std::atomic<bool> finished{false};
  std::thread worker([&] {
    try {
      sum = augment_samples(c.model, c.out, o);
    } catch (...) {
      error = std::current_exception();
    }
    finished = true;
  });
  while (!finished) {
    progress.draw();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  worker.join();
  progress.finish();
  if (error) std::rethrow_exception(error);
  const double rate = sum.seconds > 0 ? double(sum.computed) / sum.seconds : 0.0;
  if (c.json) {
    const nlohmann::ordered_json js = {{"file", c.out},
                                       {"first", sum.first},
                                       {"rows", sum.rows},
                                       {"computed", sum.computed},
                                       {"resumed_at", sum.resumed_at},
                                       {"colliding", sum.colliding},
                                       {"seconds", sum.seconds},
                                       {"samples_per_s", rate},
                                       {"threads", c.threads > 0 ? c.threads : int(std::max(1u, std::thread::hardware_concurrency()))},
                                       {"complete", sum.complete}};
    std::printf("%s\n", js.dump().c_str());
    return;
  }
  if (sum.computed == 0)
    std::printf("%s: samples [%lld, %lld) already complete\n", c.out.c_str(), (long long)sum.first,
                (long long)(sum.first + sum.rows));
  else
    std::printf("%s: samples [%lld, %lld): %lld computed%s, %lld colliding (%.1f%%), %.1f samples/s\n",
                c.out.c_str(), (long long)sum.first, (long long)(sum.first + sum.rows),
                (long long)sum.computed,
                sum.resumed_at > 0 ? (" (resumed at row " + std::to_string(sum.resumed_at) + ")").c_str() : "",
                (long long)sum.colliding, 100.0 * double(sum.colliding) / double(sum.computed), rate);
}

void parse_indices(const std::string& s, std::int64_t& a, std::int64_t& b) {
  const auto colon = s.find(':');
  try {
    if (colon == std::string::npos) throw std::invalid_argument(s);
    size_t p1 = 0, p2 = 0;
    a = std::stoll(s.substr(0, colon), &p1);
    b = std::stoll(s.substr(colon + 1), &p2);
    if (p1 != colon || p2 != s.size() - colon - 1) throw std::invalid_argument(s);
  } catch (const std::logic_error&) {
    throw InvalidArgument("--indices " + s + ": expected A:B (samples A..B-1)");
  }
}

}  // namespace

void register_data(CLI::App& app) {
  {
    auto c = std::make_shared<AugmentCli>();
    CLI::App* cmd = app.add_subcommand(
        "augment",
        "Stage-2 training data: samples latent codes uniformly in the model's 1.2x latent box, "
        "decodes them and labels each with the exact detector (pairs, energy = sum PD^2, "
        "per-domain energies) into an HDF5 file. Resumes an interrupted run with the same "
        "arguments; --shard splits one run across processes (see merge).");
    cmd->add_option("--model", c->model, "model folder from train-embedding")->required();
    cmd->add_option("--samples", c->samples, "M, samples of the whole run")->required()
        ->check(cli::positive_number());
    cmd->add_option("--seed", c->seed, "sample i depends only on (seed, i)")->required()->check(cli::seed_value());
    cmd->add_option("--out", c->out, "output .h5 file (resumed when it exists)")->required();
    cmd->add_option("--threads", c->threads, "worker threads (default: all cores)")
        ->check(cli::non_negative_number());
    cmd->add_option("--shard", c->shard,
                    "i/n: this process writes samples [floor(i M/n), floor((i+1) M/n)) (default 0/1)");
    cmd->add_option("--block", c->block,
                    "samples per block: memory use and what an interruption loses (default 256)")
        ->check(cli::positive_number());
    cmd->add_option("--vertex-energy", c->vertex_energy,
                    "also store the per-vertex energy of samples 0..S-1 (default 0)")
        ->check(cli::non_negative_number());
    cmd->add_flag("--clearance", c->clearance,
                  "also label each sample's clearance (the smallest distance between sampled vertices "
                  "that are apart in the reference pose; the target of train-detector --clearance-weight)");
    cmd->add_option("--clearance-points", c->clearance_points, "vertices sampled for --clearance")
        ->check(cli::number_range(2, 1 << 20))
        ->capture_default_str();
    cmd->add_option("--clearance-exclusion", c->clearance_exclusion,
                    "pairs nearer than this x the reference's extent at rest are ignored")
        ->check(cli::number_range(0.0, 10.0))
        ->capture_default_str();
    cmd->add_option("--contacts", c->contacts,
                    "R >= 1: also label each sample's contact types with R geodesic regions of the "
                    "model's reference (which region pairs its intersecting triangle pairs join; "
                    "/contacts bit rows, the target of train-detector --contact-weight)")
        ->check(cli::positive_number());
    cmd->add_flag("--json", c->json,
                  "print one JSON object: file, first, rows, computed, resumed_at, colliding, "
                  "seconds, samples_per_s, threads, complete");
    cmd->callback([c] { run_augment(*c); });
  }
  {
    auto out = std::make_shared<std::string>();
    auto shards = std::make_shared<std::vector<std::string>>();
    CLI::App* cmd = app.add_subcommand(
        "merge",
        "Joins the shards of one augment run (identical arguments except --shard, all complete, "
        "covering every sample once) into one file identical to a single run's.");
    cmd->add_option("--out", *out, "merged .h5 file")->required();
    cmd->add_option("shards", *shards, "shard files")->required();
    cmd->callback([out, shards] {
      check_output_file(*out, "--out", *shards, kHdf5Magic, "an HDF5 samples file");
      const OutputLock out_lock = lock_output_file(*out);
      merge_samples(*shards, *out);
      const SamplesInfo in = read_samples_info(*out);
      std::printf("%s: %lld samples from %zu shards\n", out->c_str(), (long long)in.total,
                  shards->size());
    });
  }
  {
    auto model = std::make_shared<std::string>(), data = std::make_shared<std::string>(),
         indices = std::make_shared<std::string>(), out = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand(
        "decode",
        "Decodes stored samples back to meshes: DIR/<index>.obj for samples A..B-1 and "
        "DIR/labels.json {\"<index>\": {colliding, pairs, energy}}.");
    cmd->add_option("--model", *model, "the model folder the samples were made with")->required();
    cmd->add_option("--data", *data, "samples file from augment or merge")->required();
    cmd->add_option("--indices", *indices, "A:B, samples A..B-1")->required();
    cmd->add_option("--out", *out, "output folder")->required();
    cmd->callback([=] {
      std::int64_t a = 0, b = 0;
      parse_indices(*indices, a, b);
      decode_samples(*model, *data, a, b, *out);
      std::printf("%s: %lld meshes and labels.json\n", out->c_str(), (long long)(b - a));
    });
  }
}

}  // namespace lcol::cli
