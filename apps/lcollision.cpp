// lcollision: learned self-collision detection and response for human body meshes.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <new>

#include "commands.h"
#include "mesh/errors.h"

int main(int argc, char** argv) {
  CLI::App app{
      "lcollision: exact and learned self-collision detection for families of meshes of one "
      "topology (LCollision, Tan et al. AAAI 2021)."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "lcollision 0.1.0");
  lcol::cli::register_check(app);
  lcol::cli::register_body(app);
  lcol::cli::register_acap(app);
  lcol::cli::register_embedding(app);
  lcol::cli::register_data(app);
  lcol::cli::register_detector(app);
  lcol::cli::register_response(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const lcol::Error& e) {
    std::fprintf(stderr, "lcollision: error: %s\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "lcollision: error: out of memory\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lcollision: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
