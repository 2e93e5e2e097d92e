#pragma once
// Subcommand groups of the intentloop CLI. Each registers its subcommands on the
// app and sets their callbacks; callbacks throw on failure and main() reports it.

#include <CLI/CLI.hpp>

namespace intentloop::cli {

void register_map_commands(CLI::App& app);
void register_intents_commands(CLI::App& app);
void register_sumo_commands(CLI::App& app);
void register_eval_commands(CLI::App& app);
void register_demo_command(CLI::App& app);

}  // namespace intentloop::cli
