// intentloop-core: every command of the intentloop CLI. Users start the front
// (front_main.cpp), which runs the light commands itself and execs this.

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{intentloop::cli::kAppDescription};
  app.require_subcommand(1);
  app.set_version_flag("--version", intentloop::cli::kVersion);
  intentloop::cli::register_map_commands(app);
  intentloop::cli::register_intents_commands(app);
  intentloop::cli::register_sumo_commands(app);
  intentloop::cli::register_eval_commands(app);
  intentloop::cli::register_demo_command(app);
  intentloop::cli::register_predictor_commands(app);
  intentloop::cli::register_run_command(app);
  intentloop::cli::register_drive_command(app);
  intentloop::cli::register_sweep_commands(app);
  intentloop::cli::register_train_command(app);
  intentloop::cli::register_womd_commands(app);
  return intentloop::cli::run_app(app, argc, argv);
}
