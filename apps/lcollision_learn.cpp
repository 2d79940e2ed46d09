// lcollision-learn: the learning commands of lcollision (stage 1, labelled data, stage 2,
// response). `lcollision <command>` runs this program; it can also be run directly.
#include "cli_main.h"
#include "commands.h"

int main(int argc, char** argv) {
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
