#pragma once
// Runs a scenario in SUMO for one or more seeds and records samples to HDF5.

#include <array>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "bridge/sumo/sumo_session.hpp"
#include "sim/scenario/scenario.hpp"

namespace intentloop {

struct RecordOptions {
  std::vector<std::uint64_t> seeds;  ///< Empty: the scenario's own seed.
  SessionOptions session;
  std::filesystem::path cache_dir = "build/cache";
  double neighbour_radius_m = 100.0;
  bool progress = true;
};

struct RecordStats {
  std::size_t samples = 0;
  std::array<std::size_t, 3> samples_by_class{};
  std::int64_t steps = 0;
  std::map<std::string, std::size_t> events_by_type;  ///< Collision and off-road events (per step).
  std::map<std::string, std::size_t> violations_by_type;   ///< Injected violations.
  std::map<std::string, std::size_t> samples_by_violation; ///< Sample labels, "none" included.
  std::size_t red_light_misses = 0;  ///< Red-light runs that met a light that was no longer red.
  double simulate_s = 0.0;  ///< Wall time in SUMO steps, TraCI reads and commands (violations, corner speeds).
  /// Wall time cutting, labelling, checking and writing samples (RunSampler), on its own thread.
  double samples_s = 0.0;
  double write_s = 0.0;  ///< Wall time the simulation waited for that thread.
};

/// Records every agent with a full history every `sample_every` seconds after
/// warm-up, for each seed in turn, into `output` (written atomically: a failure
/// anywhere leaves no file). SUMO errors are SumoErrors naming the run.
/// Several seeds of a scenario with violations need the libtraci backend here
/// (libsumo: record_seeds_in_parallel); std::invalid_argument otherwise.
RecordStats record_dataset(const Scenario& scenario, const RecordOptions& options, const std::filesystem::path& output);

/// The command that records one seed into a file, run as its own process
/// (libsumo holds one simulation per process).
using SeedRecorder = std::function<std::vector<std::string>(std::uint64_t seed, const std::filesystem::path& output)>;

/// Records every seed of `options.seeds` in its own process, up to `jobs` at a
/// time, and merges them into `output` in seed-list order: the same bytes as
/// record_dataset of all seeds in one process. A failed seed fails the whole
/// recording with an error naming the seed and its stderr; no output is left.
void record_seeds_in_parallel(const Scenario& scenario, const RecordOptions& options, const std::filesystem::path& output,
                              int jobs, const SeedRecorder& command);

}  // namespace intentloop
