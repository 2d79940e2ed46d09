// The shared main() body of the lcollision executables: parse, run, and turn every error
// into one line "lcollision: error: ..." with exit status 1 (CLI11 usage errors: the same one
// line, with CLI11's exit code; --help prints the help and exits 0).
#pragma once
#include <CLI/CLI.hpp>

#include <limits.h>
#include <unistd.h>

#include <cstdio>
#include <string>
#include <exception>
#include <new>

#include "mesh/errors.h"

namespace lcol::cli {

// The path of the executable `name` in the folder of the running one (/proc/self/exe), or
// `name` alone (found on PATH) when that cannot be read.
inline std::string executable_beside(const std::string& name) {
  char self[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0) return name;
  self[n] = 0;
  const std::string s(self);
  return s.substr(0, s.rfind('/') + 1) + name;
}

inline int run_app(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --help-all, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "lcollision: error: %s (see --help)\n", e.what());
    return e.get_exit_code();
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

constexpr const char* kDescription =
    "lcollision: exact and learned self-collision detection for families of meshes of one "
    "topology (LCollision, Tan et al. AAAI 2021).";

}  // namespace lcol::cli
