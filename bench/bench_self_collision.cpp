// Exact self-collision per new pose, single thread, on SCAPE and vlasic-samba, with three
// methods in one process:
//   Ours        - detector built once per topology; per pose: refit, traversal, exact tests,
//                 penetration depths and per-vertex energies.
//   FclPaper    - FCL 0.7 as the LCollision paper used it: BVHModel<OBBRSS> built per pose,
//                 collided with itself through fcl::collide, adjacent pairs filtered after.
//   FclSelf     - FCL BVHModel<AABB> built per pose, adjacency-filtering self-traversal.
// Iteration k checks pose 7k mod N (7 is coprime to 71 and 150); the counter median_ms is the median
// per-pose time. After the run, the speed-ups of Ours against both FCL variants are printed.
//
//   build/bench/bench_self_collision [--benchmark_filter=scape]
// Data: LCOL_SHARED_DATA (../shared/data by default), overridable with the environment
// variable LCOL_SHARED_DATA.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>

#include "collision/fcl_baseline.h"
#include "collision/self_collision.h"
#include "mesh/family.h"

using namespace lcol;

namespace {

std::string data_root() {
  const char* env = std::getenv("LCOL_SHARED_DATA");
  return env ? env : LCOL_SHARED_DATA;
}

const MeshFamily& family(const std::string& name) {
  static std::map<std::string, MeshFamily> cache;
  auto it = cache.find(name);
  if (it == cache.end()) it = cache.emplace(name, load_family(data_root() + "/" + name)).first;
  return it->second;
}

template <class Fn>
void run_poses(benchmark::State& state, const MeshFamily& fam, Fn&& fn) {
  std::vector<double> ms;
  size_t i = 0, pairs = 0;
  for (auto _ : state) {
    const auto a = std::chrono::steady_clock::now();
    pairs += fn(fam.poses[i]);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
    i = (i + 7) % fam.poses.size();  // stride 7: early iterations sample the whole family
  }
  std::sort(ms.begin(), ms.end());
  state.counters["median_ms"] = ms.empty() ? 0 : ms[ms.size() / 2];
  state.counters["pairs_per_pose"] = double(pairs) / std::max<size_t>(1, ms.size());
  state.counters["triangles"] = double(fam.F.rows());
}

void BM_Ours(benchmark::State& state, const std::string& name) {
  const MeshFamily& fam = family(name);
  const SelfCollisionDetector det(fam.F, fam.poses[0]);
  run_poses(state, fam, [&](const Vertices& V) { return det.detect(V).pairs.size(); });
}
void BM_FclPaper(benchmark::State& state, const std::string& name) {
  const MeshFamily& fam = family(name);
  run_poses(state, fam, [&](const Vertices& V) { return fcl_paper_self_collisions(V, fam.F).size(); });
}
void BM_FclSelf(benchmark::State& state, const std::string& name) {
  const MeshFamily& fam = family(name);
  run_poses(state, fam,
            [&](const Vertices& V) { return fcl_self_traversal_collisions(V, fam.F).size(); });
}

// Console output plus a closing table of speed-ups from the median_ms counters.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      auto it = r.counters.find("median_ms");
      if (it != r.counters.end()) median_[r.run_name.function_name] = it->second.value;
    }
  }
  void Finalize() override {
    ConsoleReporter::Finalize();
    for (const std::string ds : {"scape", "vlasic-samba"}) {
      auto get = [&](const std::string& m) {
        auto it = median_.find(m + "/" + ds);
        return it == median_.end() ? -1.0 : it->second;
      };
      const double ours = get("Ours"), paper = get("FclPaper"), self = get("FclSelf");
      if (ours <= 0) continue;
      std::printf("%s: median per pose: ours %.3f ms", ds.c_str(), ours);
      if (paper > 0) std::printf(", FCL as in the paper %.2f ms (%.0fx)", paper, paper / ours);
      if (self > 0) std::printf(", FCL self-traversal %.2f ms (%.1fx)", self, self / ours);
      std::printf("\n");
    }
  }

 private:
  std::map<std::string, double> median_;
};

}  // namespace

int main(int argc, char** argv) {
  for (const std::string ds : {"scape", "vlasic-samba"}) {
    benchmark::RegisterBenchmark(("Ours/" + ds).c_str(), BM_Ours, ds)->Unit(benchmark::kMillisecond)->MinTime(1.0);
    benchmark::RegisterBenchmark(("FclSelf/" + ds).c_str(), BM_FclSelf, ds)->Unit(benchmark::kMillisecond)->MinTime(1.0);
    benchmark::RegisterBenchmark(("FclPaper/" + ds).c_str(), BM_FclPaper, ds)->Unit(benchmark::kMillisecond)->MinTime(3.0);
  }
  benchmark::Initialize(&argc, argv);
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}
