#pragma once
// The top-level commands of the intentloop CLI, named and described once:
// the core (every command, main.cpp) and the front (front_main.cpp, which
// prints the overview and runs the commands that need none of SUMO, DDS,
// HDF5, cairo or torch, and hands every other one to the core) both read it.

#include <CLI/CLI.hpp>

#include <string>
#include <string_view>

namespace intentloop::cli {

inline constexpr const char* kAppDescription =
    "intentloop: closed-loop testbed for intent-query trajectory prediction (static, dynamic and mixed MTR intention points)";
inline constexpr const char* kVersion = "intentloop 0.1.0";

struct CommandInfo {
  std::string_view name;
  std::string_view description;
};

inline constexpr CommandInfo kCommands[] = {
    {"map", "Inspect a SUMO network as a lane graph"},
    {"intents", "Static, dynamic and mixed intention points"},
    {"scenario", "Scenario files: compile them into SUMO inputs"},
    {"record", "Run a scenario in SUMO and record samples (HDF5, bridge/data/DATASET.md)"},
    {"dataset", "Inspect recorded datasets"},
    {"eval", "Score a predictor under an intent mode, or a WOMD submission's predictions, on a recorded dataset (WOMD metrics)"},
    {"calibrate", "Fit a trained model's mode probabilities to a validation dataset (a temperature per class) and write the calibrated model"},
    {"fit-adaptive",
     "Fit adaptive intents on a validation dataset: the dynamic model where a target's last second followed the road graph, "
     "another model elsewhere; writes the bundle that --intents adaptive runs"},
    {"report",
     "Compare eval folders side by side (-o a markdown file), or merge sweep folders and their shards into one "
     "comparison with 95% CIs and a figure per metric (-o a folder)"},
    {"demo", "Run the main job on the built-in default scenario (grid_small)"},
    {"predictor", "Run a predictor as a node that other processes talk to over DDS"},
    {"run", "Drive SUMO, ask a predictor at every tick (in process or over DDS) and score what it says"},
    {"replay", "A closed-loop run as a video (.mp4 or .gif): drives it again and draws every tick"},
    {"drive",
     "Closed loop: our planner drives the scenario's ego on a predictor's predictions; writes closed_loop.json and ego.csv"},
    {"sweep",
     "Run a matrix of closed-loop runs (scenarios x predictors x violation scales x seeds), resumable (sim/sweep/SWEEP.md)"},
    {"train", "Train the MTR-style model on recorded datasets (resumes from OUTPUT's checkpoint)"},
    {"export", "Write a recorded dataset in another format: WOMD Scenario protos in TFRecord files"},
    {"import", "Read another format into a dataset: WOMD Scenario protos in TFRecord files"},
};

/// The description of a top-level command; throws std::logic_error for a name not in kCommands.
std::string describe(std::string_view name);

/// Parses and runs `app`: CLI11's messages for bad options, "intentloop: error:
/// ..." and exit status 1 for a command that throws.
int run_app(CLI::App& app, int argc, char** argv);

}  // namespace intentloop::cli
