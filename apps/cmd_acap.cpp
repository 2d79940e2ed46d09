// `lcollision acap roundtrip --family DIR [--reference FILE] [--json]`: ACAP features of every
// pose relative to the reference, reconstructed back to vertex positions; prints the error of
// the round trip (RMS vertex distance over the bounding-box diagonal of the input pose).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "acap/features.h"
#include "cli_io.h"
#include "commands.h"
#include "mesh/errors.h"
#include "mesh/family.h"
#include "progress.h"

namespace lcol::cli {
namespace {

struct AcapRoundtripOptions {
  std::string family;
  std::string reference;
  bool json = false;
};

void run_roundtrip(const AcapRoundtripOptions& o) {
  const MeshFamily fam = load_family(o.family);
  const int ref = reference_pose(fam, o.reference);
  const DeformationModel model = reference_model(fam, ref);
  const std::vector<AcapFeatures> X = acap_features(model, fam.poses);
  Progress progress("roundtrip", (long long)X.size(), "poses");
  double worst = 0, sum = 0;
  std::vector<double> decode_ms;
  for (size_t p = 0; p < X.size(); ++p) {
    const Vertices& V = fam.poses[p];
    const auto t0 = std::chrono::steady_clock::now();
    const Vertices W = model.reconstruct(gradients_from_acap(X[p]), V.colwise().mean().transpose());
    decode_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    const double diag = (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
    const double e = std::sqrt((V - W).rowwise().squaredNorm().mean()) / diag;
    worst = std::max(worst, e);
    sum += e;
    progress.add();
    progress.draw();
  }
  progress.finish();
  std::sort(decode_ms.begin(), decode_ms.end());
  const double median = decode_ms[decode_ms.size() / 2];
  if (o.json) {
    nlohmann::ordered_json j = {{"meshes", X.size()},
                                {"vertices", model.num_vertices()},
                                {"max_rel_error", worst},
                                {"mean_rel_error", sum / X.size()},
                                {"reference", fam.files[ref]},
                                {"factor_ms", 1e3 * model.factor_seconds()},
                                {"decode_median_ms", median}};
    std::printf("%s\n", json_text(j).c_str());
  } else {
    std::printf("%zu meshes, %d vertices: round-trip error max %.3g, mean %.3g of the bounding-box "
                "diagonal (factor %.1f ms, decode median %.3f ms)\n",
                X.size(), model.num_vertices(), worst, sum / X.size(), 1e3 * model.factor_seconds(),
                median);
  }
}

}  // namespace

void register_acap(CLI::App& app) {
  CLI::App* acap = app.add_subcommand("acap", "ACAP deformation features of a mesh family");
  acap->require_subcommand(1);
  auto o = std::make_shared<AcapRoundtripOptions>();
  CLI::App* rt = acap->add_subcommand(
      "roundtrip",
      "features of every pose (float64, unscaled) reconstructed back to vertices; reports the "
      "RMS vertex error over the bounding-box diagonal");
  rt->add_option("--family", o->family, "folder of meshes of one topology")->required();
  rt->add_option("--reference", o->reference, "reference pose file (default: the first file)");
  rt->add_flag("--json", o->json,
               "print {\"meshes\",\"vertices\",\"max_rel_error\",\"mean_rel_error\",...}");
  rt->callback([o] { run_roundtrip(*o); });
}

}  // namespace lcol::cli
