// ACAP reconstruction cost on SCAPE and vlasic-samba, single thread: the one-off
// factorisation beside the per-pose decode (features -> deformation gradients -> vertex
// positions), with and without one step of iterative refinement.
//   build/bench/bench_acap
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <map>

#include "acap/features.h"
#include "mesh/family.h"

using namespace lcol;

namespace {

std::string data_root() {
  const char* env = std::getenv("LCOL_SHARED_DATA");
  return env ? env : LCOL_SHARED_DATA;
}

struct Data {
  MeshFamily fam;
  std::vector<AcapFeatures> X;
};

const Data& data(const std::string& name) {
  static std::map<std::string, Data> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    Data d;
    d.fam = load_family(data_root() + "/" + name);
    const DeformationModel model(d.fam.F, d.fam.poses[0]);
    d.X = acap_features(model, d.fam.poses);
    it = cache.emplace(name, std::move(d)).first;
  }
  return it->second;
}

void BM_Factor(benchmark::State& state, const std::string& name) {
  const Data& d = data(name);
  for (auto _ : state) {
    DeformationModel model(d.fam.F, d.fam.poses[0]);
    benchmark::DoNotOptimize(&model);
  }
}

void BM_Decode(benchmark::State& state, const std::string& name, int refinement) {
  const Data& d = data(name);
  DeformationOptions opt;
  opt.refinement_steps = refinement;
  const DeformationModel model(d.fam.F, d.fam.poses[0], opt);
  size_t i = 0;
  for (auto _ : state) {
    Vertices V = model.reconstruct(gradients_from_acap(d.X[i]));
    benchmark::DoNotOptimize(V.data());
    i = (i + 1) % d.X.size();
  }
}

}  // namespace

int main(int argc, char** argv) {
  for (const std::string ds : {"scape", "vlasic-samba"}) {
    benchmark::RegisterBenchmark(("Factor/" + ds).c_str(), BM_Factor, ds)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("Decode/" + ds).c_str(), BM_Decode, ds, 0)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);
    benchmark::RegisterBenchmark(("DecodeRefined/" + ds).c_str(), BM_Decode, ds, 1)->Unit(benchmark::kMillisecond)->Repetitions(5)->ReportAggregatesOnly(true);
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
