// The shared main() body of the lcollision executables: parse, run, and turn every error
// into one line "lcollision: error: ..." with exit status 1 (CLI11 usage errors: the same one
// line, with CLI11's exit code; --help prints the help and exits 0). A first argument that is
// neither an option nor a subcommand is reported as "unknown command 'WORD'" (CLI11's
// ExtrasError exit code).
#pragma once
#include <CLI/CLI.hpp>

#include <limits.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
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

// libgomp (libtorch's intra-op threads) reads OMP_WAIT_POLICY when it is loaded; its default
// lets idle threads spin, which on busy cores makes two threads several times slower than one
// (see set_torch_threads in src/nn/torch_util.h). Sets PASSIVE unless the user chose a policy.
inline void prefer_sleeping_openmp_threads() { setenv("OMP_WAIT_POLICY", "PASSIVE", 0); }

// True when ARGV asks for more than one thread: "--threads N" or "--threads=N" with N > 1.
inline bool asks_for_threads(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    std::string v;
    if (a == "--threads" && i + 1 < argc) v = argv[i + 1];
    else if (a.rfind("--threads=", 0) == 0) v = a.substr(10);
    else continue;
    char* end = nullptr;
    const long n = std::strtol(v.c_str(), &end, 10);
    if (end != v.c_str() && *end == 0 && n > 1) return true;
  }
  return false;
}

// The first argument when it names no subcommand of `app` (nor is an option): "" otherwise.
inline std::string unknown_command(CLI::App& app, int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') return "";
  const std::string word = argv[1];
  const auto named = app.get_subcommands([](CLI::App* s) { return !s->get_name().empty(); });
  for (const CLI::App* s : named)
    if (s->check_name(word)) return "";
  return named.empty() ? "" : word;
}

// An error message as one line: libtorch's c10::Error appends its C++ backtrace ("Exception
// raised from ... frame #0 ...", on a new line) after the message, which is cut off; any
// other control character left (a newline or tab inside a file name, say) is written as an
// escape (\n, \t, \r, \xHH), so the line still names the file completely.
inline std::string one_line(const char* what) {
  std::string s(what ? what : "");
  const size_t raised = s.find("Exception raised from ");
  if (raised != std::string::npos) s.resize(raised);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\n' || s.back() == '\r')) s.pop_back();
  std::string out;
  out.reserve(s.size());
  for (const char ch : s) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c != 0x7f) out += ch;
    else if (c == '\n') out += "\\n";
    else if (c == '\t') out += "\\t";
    else if (c == '\r') out += "\\r";
    else {
      static const char* hex = "0123456789abcdef";
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    }
  }
  return out;
}

// Every option of `app` and its subcommands that takes a value refuses an empty one
// (`--epochs ""`, an unset shell variable): CLI11 converts "" to 0 without a word.
inline void refuse_empty_values(CLI::App& app) {
  for (CLI::Option* opt : app.get_options())
    if (opt->get_type_size_max() > 0 && opt->get_name() != "--help" && opt->get_name() != "--help-all")
      opt->check(CLI::Validator(
          [](std::string& v) { return v.empty() ? std::string("expected a value, got ''") : std::string(); }, ""));
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) refuse_empty_values(*sub);
}

inline int run_app(CLI::App& app, int argc, char** argv) {
  refuse_empty_values(app);
  // CLI11 would say "A subcommand is required" about `lcollision nosuch`.
  if (const std::string w = unknown_command(app, argc, argv); !w.empty()) {
    std::fprintf(stderr, "lcollision: error: unknown command '%s' (see lcollision --help)\n",
                 w.c_str());
    return static_cast<int>(CLI::ExitCodes::ExtrasError);
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {  // --help, --help-all, --version
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "lcollision: error: %s (see --help)\n", e.what());
    return e.get_exit_code();
  } catch (const lcol::Error& e) {
    std::fprintf(stderr, "lcollision: error: %s\n", one_line(e.what()).c_str());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "lcollision: error: out of memory\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lcollision: error: %s\n", one_line(e.what()).c_str());
    return 1;
  }
  return 0;
}

constexpr const char* kDescription =
    "lcollision: exact and learned self-collision detection for families of meshes of one "
    "topology (LCollision, Tan et al. AAAI 2021).";

}  // namespace lcol::cli
