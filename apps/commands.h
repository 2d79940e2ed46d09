// Subcommands of the lcollision tool. Each register_* adds its CLI11 subcommand; the
// callback runs the command and throws lcol::Error on bad input.
#pragma once
#include <CLI/CLI.hpp>

namespace lcol::cli {

void register_check(CLI::App& app);
void register_body(CLI::App& app);
void register_acap(CLI::App& app);
void register_embedding(CLI::App& app);
void register_data(CLI::App& app);
void register_detector(CLI::App& app);
void register_active(CLI::App& app);
void register_response(CLI::App& app);
void register_bench(CLI::App& app);
void register_report(CLI::App& app);
void register_demo(CLI::App& app);

}  // namespace lcol::cli
