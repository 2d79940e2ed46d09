// lcollision-learn: the learning commands of lcollision (stage 1, labelled data, stage 2,
// response). `lcollision <command>` runs this program; it can also be run directly.
#include <malloc.h>
#include <unistd.h>

#include <cstdlib>

#include "cli_main.h"
#include "commands.h"

int main(int argc, char** argv) {
  // Run directly (not through `lcollision`) with --threads N > 1 and no OpenMP wait policy
  // chosen: start again with OMP_WAIT_POLICY=PASSIVE, which libgomp reads only at load time
  // (one more start of libtorch, ~0.6 s, only in that case; if exec fails, run as is).
  if (!std::getenv("OMP_WAIT_POLICY") && lcol::cli::asks_for_threads(argc, argv)) {
    lcol::cli::prefer_sleeping_openmp_threads();
    execv("/proc/self/exe", argv);
  }
  // The networks' activations are tensors of a few MB, allocated and freed at every layer.
  // glibc would mmap and unmap each (page faults and zeroing took ~20% of inference): keep
  // blocks up to 32 MB in the heap and do not trim it eagerly.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  CLI::App app{lcol::cli::kDescription, "lcollision"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "lcollision 0.1.0");
  lcol::cli::register_embedding(app);
  lcol::cli::register_data(app);
  lcol::cli::register_detector(app);
  lcol::cli::register_active(app);
  lcol::cli::register_bench(app);
  lcol::cli::register_response(app);
  return lcol::cli::run_app(app, argc, argv);
}
