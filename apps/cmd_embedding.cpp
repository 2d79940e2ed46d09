// Stage 1 commands:
//   lcollision train-embedding --family DIR --out MODEL_DIR [--z0 K] [--z2 D] [--seed S] ...
//   lcollision sample-poses --model MODEL_DIR --count N --seed S --out DIR
//   lcollision domains --model MODEL_DIR --out FILE.ply
#include <tbb/parallel_for.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_checks.h"
#include "cli_io.h"
#include "commands.h"
#include "mesh/output_lock.h"
#include "mesh/errors.h"
#include "mesh/family.h"
#include "mesh/io.h"
#include "nn/embedding_eval.h"
#include "nn/pose_space.h"
#include "progress.h"
#include "report/plots.h"

namespace fs = std::filesystem;

namespace lcol::cli {
namespace {

struct TrainOptions {
  std::string family, out, reference;
  EmbeddingOptions emb;
  int holdout_every = 0;
  double unit_mm = 1000;  // millimetres per mesh unit, for the *_mm errors (1000: metres)
  bool json = false;
  bool restart_on_mismatch = false;  // a checkpoint of other data or options is removed, not refused
};

nlohmann::ordered_json errors_json(const ReconstructionErrors& e, double unit_mm) {
  return {{"poses", e.poses},
          {"level1_mm", unit_mm * e.level1},
          {"bilevel_mm", unit_mm * e.bilevel},
          {"pca_mm", unit_mm * e.pca}};
}

void run_train(const TrainOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  // The mark of the files as they were read: hashed before and after loading, so that a file
  // changed meanwhile cannot pair the new bytes' mark with a model of the old ones.
  const std::vector<std::string> files = family_file_list(o.family);
  const std::string family_hash = family_files_hash(files);
  const MeshFamily fam = load_family(files);
  if (family_files_hash(files) != family_hash)
    throw Error("train-embedding: the files of " + o.family + " changed while they were read; rerun");
  const int ref = reference_pose(fam, o.reference);
  std::vector<Vertices> train, heldout;
  std::vector<std::string> train_files, heldout_files;
  for (size_t i = 0; i < fam.poses.size(); ++i) {
    const bool hold = o.holdout_every > 0 && (i + 1) % size_t(o.holdout_every) == 0 && int(i) != ref;
    (hold ? heldout : train).push_back(fam.poses[i]);
    (hold ? heldout_files : train_files).push_back(fam.files[i]);
  }
  if (train.size() < 2)
    throw InvalidArgument("train-embedding: --holdout-every " + std::to_string(o.holdout_every) +
                          " leaves " + std::to_string(train.size()) + " of the " +
                          std::to_string(fam.poses.size()) + " poses to train on (need at least 2)");
  const DeformationModel model = reference_model(fam, ref);
  const std::vector<AcapFeatures> X = acap_features(model, train);
  const FeatureScaling scaling = FeatureScaling::fit(X);
  MatrixXfR S(Eigen::Index(X.size()), 9 * model.num_vertices());
  for (size_t i = 0; i < X.size(); ++i) S.row(Eigen::Index(i)) = scaling.scale(X[i]).transpose();

  make_output_folder(o.out, "--out");
  const OutputLock out_lock(o.out);  // another run training into the folder is refused
  Progress progress("train-embedding", (long long)(o.emb.epochs1 + o.emb.epochs2), "epochs");
  double last_loss[3] = {0, 0, 0};
  const std::string checkpoint = o.out + "/checkpoint.pt";
  auto train_model = [&] {
    return BilevelEmbedding::train(S, fam.F, fam.poses[ref], o.emb, checkpoint, [&](const TrainProgress& p) {
      last_loss[p.level] = p.loss;
      progress.add();
      progress.draw();
    });
  };
  BilevelEmbedding emb = [&] {
    try {
      return train_model();
    } catch (const CheckpointMismatch&) {
      if (!o.restart_on_mismatch) throw;
      // Thrown before any epoch: nothing of this run is lost, only the other training's state.
      std::error_code ec;
      fs::remove(checkpoint, ec);
      if (ec) throw IoError(checkpoint, "is for other data or options and cannot be removed: " + ec.message());
      std::fprintf(stderr, "train-embedding: %s is for other data or options; removed, training from the start\n",
                   checkpoint.c_str());
      return train_model();
    }
  }();
  progress.finish();
  const MatrixXfR Z = emb.encode(S);
  PoseSpace space(TriMesh{fam.poses[ref], fam.F}, scaling, std::move(emb), LatentBox::from_codes(Z));
  const EmbeddingEvaluation ev = evaluate_embedding(space, S, train, heldout);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // How local the domains are: vertices whose strongest domain is k, and the mean strength.
  const MatrixXfR M = space.embedding().attention();
  std::vector<int> domain_sizes(size_t(M.rows()), 0);
  double mean_max = 0;
  for (Eigen::Index i = 0; i < M.cols(); ++i) {
    Eigen::Index k;
    mean_max += M.col(i).maxCoeff(&k);
    ++domain_sizes[size_t(k)];
  }
  mean_max /= double(M.cols());
  nlohmann::ordered_json report = {
      {"family", o.family},
      {"family_hash", family_hash},
      {"reference", fam.files[ref]},
      {"train_poses", train.size()},
      {"heldout_poses", heldout.size()},
      {"holdout_every", o.holdout_every},
      {"z0", o.emb.z0},
      {"z2", o.emb.z2},
      {"latent_dim", space.latent_dim()},
      {"pca_dims", ev.pca_dims},
      {"epochs1", o.emb.epochs1},
      {"epochs2", o.emb.epochs2},
      {"seed", o.emb.seed},
      {"domain_sizes", domain_sizes},
      {"mean_max_attention", mean_max},
      {"final_loss_level1", last_loss[1]},
      {"final_loss_level2", last_loss[2]},
      {"train", errors_json(ev.train, o.unit_mm)},
      {"heldout", ev.heldout.poses > 0 ? nlohmann::json(errors_json(ev.heldout, o.unit_mm)) : nlohmann::json()},
      {"seconds", seconds},
      {"unit_mm", o.unit_mm},
      {"units", "*_mm: RMS vertex errors in mesh units x unit_mm (--unit-mm; 1000: meshes in metres)"}};
  nlohmann::ordered_json extra = {{"training_files", train_files}, {"report", report}};
  space.save(o.out, extra.dump());
  std::error_code ec;
  fs::remove(o.out + "/checkpoint.pt", ec);
  if (o.json) {
    std::printf("%s\n", report.dump().c_str());
  } else {
    std::printf("trained %s: %zu poses, |Zall| = %d, %.1f s\n", o.out.c_str(), train.size(),
                space.latent_dim(), seconds);
    std::printf("  RMS vertex error (mm)   level 1   bilevel   PCA(%d)\n", ev.pca_dims);
    std::printf("  train   (%3d poses)    %7.3f   %7.3f   %7.3f\n", ev.train.poses,
                o.unit_mm * ev.train.level1, o.unit_mm * ev.train.bilevel, o.unit_mm * ev.train.pca);
    if (ev.heldout.poses)
      std::printf("  held out (%3d poses)   %7.3f   %7.3f   %7.3f\n", ev.heldout.poses,
                  o.unit_mm * ev.heldout.level1, o.unit_mm * ev.heldout.bilevel, o.unit_mm * ev.heldout.pca);
  }
}

struct SampleOptions {
  std::string model, out;
  long long count = 10;
  std::uint64_t seed = 0;
};

void run_sample(const SampleOptions& o) {
  const PoseSpace space = PoseSpace::load(o.model);
  make_output_folder(o.out, "--out");
  const OutputLock out_lock(o.out);
  const MatrixXfR Z = space.box().sample(o.seed, 0, o.count);
  const std::vector<Vertices> meshes = space.decode(Z);
  for (size_t i = 0; i < meshes.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06zu.obj", i);
    write_obj((fs::path(o.out) / name).string(), meshes[i], space.faces());
  }
  std::printf("wrote %zu decoded samples of the 1.2x latent box to %s\n", meshes.size(), o.out.c_str());
}

struct DomainOptions {
  std::string model, out;
};

void run_domains(const DomainOptions& o) {
  require_ply_name(o.out, "--out");
  check_output_file(o.out, "--out", {}, "ply", "a PLY file");
  const PoseSpace space = PoseSpace::load(o.model);
  const MatrixXfR M = space.embedding().attention();  // z0 x V
  // A colour per domain (golden-angle hues); a vertex mixes them by its soft assignment.
  const int K = int(M.rows());
  std::vector<Eigen::Vector3f> palette(K);
  for (int k = 0; k < K; ++k) {
    const std::array<float, 3> c = golden_hue(k);
    palette[k] = 0.15f + 0.85f * Eigen::Vector3f(c[0], c[1], c[2]).array();
  }
  std::vector<std::array<unsigned char, 3>> colours(M.cols());
  for (Eigen::Index i = 0; i < M.cols(); ++i) {
    Eigen::Vector3f c = Eigen::Vector3f::Zero();
    for (int k = 0; k < K; ++k) c += M(k, i) * palette[k];
    for (int d = 0; d < 3; ++d) colours[i][d] = (unsigned char)std::lround(255 * std::clamp(c[d], 0.f, 1.f));
  }
  write_ply_vertex_colours(o.out, space.reference(), space.faces(), colours);
  std::printf("wrote the %d soft domains of %s to %s\n", K, o.model.c_str(), o.out.c_str());
}

}  // namespace

void register_embedding(CLI::App& app) {
  auto t = std::make_shared<TrainOptions>();
  CLI::App* train = app.add_subcommand(
      "train-embedding",
      "Stage 1: ACAP features of a family and the bilevel autoencoder; writes MODEL_DIR "
      "(resumable: an interrupted run continues from MODEL_DIR/checkpoint.pt)");
  train->add_option("--family", t->family, "folder of meshes of one topology")->required();
  train->add_option("--out", t->out, "model folder to write")->required();
  train->add_option("--reference", t->reference, "reference pose file (default: the first)");
  train->add_option("--z0", t->emb.z0, "number of domains |Z0|")->capture_default_str()->check(cli::positive_integer(4096));
  train->add_option("--z2", t->emb.z2, "latent size of each level-2 autoencoder")->capture_default_str()->check(cli::positive_integer(4096));
  train->add_option("--epochs1", t->emb.epochs1, "level-1 epochs")->capture_default_str()->check(cli::non_negative_integer());
  train->add_option("--epochs2", t->emb.epochs2, "level-2 epochs")->capture_default_str()->check(cli::non_negative_integer());
  train->add_option("--batch", t->emb.batch, "batch size")->capture_default_str()->check(cli::positive_integer());
  train->add_option("--lr", t->emb.lr, "Adam learning rate")->capture_default_str()->check(cli::positive_number());
  train->add_option("--sparsity", t->emb.sparsity, "weight of the group sparsity on C")->capture_default_str()->check(cli::non_negative_number());
  train->add_option("--seed", t->emb.seed, "random seed")->capture_default_str()->check(cli::seed_value());
  train->add_option("--threads", t->emb.threads, "libtorch threads (results reproducible per count)")->capture_default_str()->check(cli::positive_integer(1024));
  train->add_option("--holdout-every", t->holdout_every,
                    "leave every K-th pose out of training and report its reconstruction (0: none)")
      ->capture_default_str()
      ->check(cli::non_negative_integer());
  train->add_option("--unit-mm", t->unit_mm,
                    "millimetres per mesh unit, for the reported errors (1000: metres, as SCAPE and "
                    "samba; the built-in body is in decimetres: 100)")
      ->capture_default_str()
      ->check(cli::positive_number());
  train->add_flag("--json", t->json, "print the report as JSON");
  train->add_flag("--restart-on-mismatch", t->restart_on_mismatch,
                  "remove a MODEL_DIR/checkpoint.pt written for other meshes or options and train from "
                  "the start (default: refuse it)");
  train->callback([t] { run_train(*t); });

  auto s = std::make_shared<SampleOptions>();
  CLI::App* sample = app.add_subcommand(
      "sample-poses", "decode random codes of the 1.2x latent box to OBJ files (DIR/000000.obj ...)");
  sample->add_option("--model", s->model, "model folder from train-embedding")->required();
  sample->add_option("--count", s->count, "number of samples")->capture_default_str()->check(cli::positive_number());
  sample->add_option("--seed", s->seed, "random seed")->capture_default_str()->check(cli::seed_value());
  sample->add_option("--out", s->out, "output folder")->required();
  sample->callback([s] { run_sample(*s); });

  auto d = std::make_shared<DomainOptions>();
  CLI::App* dom = app.add_subcommand(
      "domains", "the learned domain decomposition (attention masks) as a PLY with vertex colours");
  dom->add_option("--model", d->model, "model folder from train-embedding")->required();
  dom->add_option("--out", d->out, "PLY file to write")->required();
  dom->callback([d] { run_domains(*d); });
}

}  // namespace lcol::cli
