// intentloop: closed-loop testbed for intent-query trajectory prediction.

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "sim/cli/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"intentloop: closed-loop testbed for intent-query trajectory prediction (static, dynamic and mixed MTR intention points)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "intentloop 0.1.0");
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
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "intentloop: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
