#pragma once
// Subcommand groups of the intentloop CLI. Each registers its subcommands on the
// app and sets their callbacks; callbacks throw on failure and main() reports it.

#include <CLI/CLI.hpp>

#include <filesystem>
#include <string>

#include "predictor/predictor.hpp"
#include "predictor/adaptive/adaptive.hpp"
#include "predictor/intents/static_intents.hpp"

namespace intentloop::cli {

void register_map_commands(CLI::App& app);
/// `map info` under `map`: both the core and the front register it.
void add_map_info_command(CLI::App* map);
void register_intents_commands(CLI::App& app);
void register_sumo_commands(CLI::App& app);
void register_eval_commands(CLI::App& app);
void register_demo_command(CLI::App& app);
void register_predictor_commands(CLI::App& app);
void register_run_command(CLI::App& app);
void register_drive_command(CLI::App& app);
void register_sweep_commands(CLI::App& app);
void register_train_command(CLI::App& app);
void register_womd_commands(CLI::App& app);

/// The static intention points every command uses unless told otherwise: fit
/// from recorded endpoints, shipped in results/intents/ (see results/README.md).
inline std::filesystem::path shipped_static_intents_file() {
  return std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "results/intents/static_64.json";
}

/// The value of a `--static` option: "" the shipped file, "builtin" the
/// synthetic kinematic prior, anything else a JSON file.
inline constexpr const char* kStaticOptionHelp =
    "Static intention points: a JSON file (from `intents fit-static`), or 'builtin' for the synthetic kinematic prior "
    "(default: results/intents/static_64.json, fit from recorded endpoints)";
inline std::filesystem::path static_intents_file(const std::string& option) {
  return option.empty() ? shipped_static_intents_file() : std::filesystem::path(option);
}
/// Accepts what make_predictor knows: a baseline's name or a trained model's path.
inline CLI::Validator predictor_validator() {
  return CLI::Validator(
      [](std::string& name) {
        try {
          check_predictor_name(name);
          return std::string();
        } catch (const std::exception& e) {
          return std::string(e.what());
        }
      },
      "PREDICTOR");
}
/// The --intents of eval, run, drive and predictor serve (train and calibrate take the first three only).
inline constexpr const char* kIntentsHelp =
    "static | dynamic | mixed | adaptive (for predictors that use intention points; adaptive: dynamic where a target's last second "
    "followed the road graph, mixed elsewhere, or an adaptive bundle's two models; default adaptive for a bundle)";
inline CLI::Validator intents_validator() { return CLI::IsMember({"static", "dynamic", "mixed", "adaptive"}); }
/// The intent mode a command runs `predictor` in: an adaptive bundle's folder
/// runs adaptive unless --intents was given; bad pairs are refused by name.
inline IntentMode intents_for(const std::string& predictor, const CLI::Option* intents_option, const std::string& intents) {
  const IntentMode mode = intents_option->count() == 0 && is_adaptive_bundle(predictor) ? IntentMode::adaptive : *parse_intent_mode(intents);
  check_predictor_intents(predictor, mode);
  return mode;
}
inline StaticIntents static_intents_of(const std::string& option) {
  return option == "builtin" ? default_static_intents() : load_static_intents(static_intents_file(option));
}

}  // namespace intentloop::cli
