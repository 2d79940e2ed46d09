// lcollision: learned self-collision detection and response for human body meshes.
//
// This executable holds the geometry commands (check, body, acap), which start at once. The
// learning commands live in lcollision-learn beside it (it links libtorch, whose static
// initialisation alone takes a noticeable fraction of a second); `lcollision <learning
// command> ...` runs it with the same arguments.
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "cli_main.h"
#include "commands.h"

namespace {

constexpr const char* kLearningCommands[] = {
    "train-embedding", "sample-poses", "domains", "augment", "merge",
    "decode",          "train-detector", "evaluate", "bench-detect", "resolve",
    "active",          "ensemble"};

int run_learning(char** argv) {
  const std::string path = lcol::cli::executable_beside("lcollision-learn");
  argv[0] = const_cast<char*>(path.c_str());
  lcol::cli::prefer_sleeping_openmp_threads();
  execv(path.c_str(), argv);
  std::fprintf(stderr, "lcollision: error: cannot run %s: %s\n", path.c_str(), std::strerror(errno));
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1)
    for (const char* c : kLearningCommands)
      if (std::strcmp(argv[1], c) == 0) return run_learning(argv);
  CLI::App app{lcol::cli::kDescription, "lcollision"};  // the usage line names it as the learning executable does
  app.require_subcommand(1);
  app.set_version_flag("--version", "lcollision 0.1.0");
  lcol::cli::register_check(app);
  lcol::cli::register_body(app);
  lcol::cli::register_acap(app);
  lcol::cli::register_report(app);
  lcol::cli::register_demo(app);
  app.footer(
      "Learning commands (each has --help): train-embedding, sample-poses, domains (stage 1); "
      "augment, merge, decode (labelled data); train-detector, evaluate, bench-detect, ensemble "
      "(stage 2); active (active learning); resolve (collision response).");
  return lcol::cli::run_app(app, argc, argv);
}
