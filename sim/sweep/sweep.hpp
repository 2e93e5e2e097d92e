#pragma once
// Sweeps (`intentloop sweep`): a matrix of closed-loop runs,
//   scenarios × predictors (with their intent modes) × violation rates × seeds,
// run as one process each, N at a time, resumable and shardable, and on a
// Slurm cluster as a job array. sim/sweep/SWEEP.md has the file format.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace intentloop {

/// One predictor of a sweep and the intent mode it runs with.
struct SweepArm {
  std::string predictor;  ///< make_predictor's names, "none", or a trained model's folder (absolute).
  std::string intents;    ///< static | dynamic | mixed.
  bool model = false;     ///< `predictor` is a trained model.
  /// "intent-kinematic-dynamic", "cv", "none", "mtr-mixed" (a model's folder,
  /// with the intent mode when it differs from the folder's name): the arm's
  /// name in paths and reports.
  std::string label() const;
};

/// One run of the matrix.
struct SweepRun {
  std::filesystem::path scenario_file;
  std::string scenario;  ///< Its name.
  SweepArm arm;
  double violation_scale = 1.0;  ///< × the scenario's violation rates.
  std::uint64_t seed = 0;
  /// scenario/arm/violations-<scale>/seed-<n>: unique, and the run's folder under runs/.
  std::string key() const;
};

struct SweepSpec {
  std::filesystem::path source;  ///< The sweep file.
  std::string name;
  std::vector<std::filesystem::path> scenarios;  ///< Resolved against the sweep file's folder.
  std::vector<SweepArm> arms;
  std::vector<double> violation_scales = {1.0};
  std::vector<std::uint64_t> seeds;
  double duration_s = 0.0;  ///< > 0: instead of each scenario's own.
};

/// Parses a sweep file; errors (ScenarioError) name the file, line and key.
SweepSpec load_sweep(const std::filesystem::path& path);

/// Every run, sorted by key: the order shards slice.
std::vector<SweepRun> expand_sweep(const SweepSpec& spec);

/// "i/N" (1-based) -> {i, N}; throws std::invalid_argument naming the text.
std::pair<int, int> parse_shard(const std::string& text);

/// The runs of shard i of N: every N-th run of the sorted list, from the i-th.
std::vector<SweepRun> shard_of(const std::vector<SweepRun>& runs, int index, int count);

struct SweepOptions {
  int jobs = 1;
  std::optional<std::pair<int, int>> shard;
  std::filesystem::path intentloop_binary;  ///< What runs each run (`drive`).
  std::filesystem::path cache_dir = "build/cache";
  bool progress = true;
};

struct SweepTally {
  std::size_t total = 0, skipped = 0, done = 0, failed = 0;
};

/// Runs what is not finished yet under out_dir/runs/<key>/ (each moved into
/// place whole once its run succeeded); a failed run leaves
/// out_dir/failed/<key>.txt with its error and does not stop the others
/// (a rerun tries it again). Prints a progress line with ETA.
SweepTally run_sweep(const SweepSpec& spec, const std::filesystem::path& out_dir, const SweepOptions& options);

struct SlurmOptions {
  std::string partition;   ///< Empty: the cluster's default.
  int tasks = 0;           ///< Array tasks (shards); 0: one per run, at most 100.
  double poll_s = 0.2;
};

/// Writes out_dir/sweep.sbatch (an array whose task i runs shard i+1 of N of
/// this sweep with the same binary), submits it with sbatch, waits for the
/// array to leave the queue and returns its job id. Throws ProcessError with
/// Slurm's message when submission fails, and std::runtime_error naming the
/// failed tasks' shards.
std::string run_sweep_on_slurm(const SweepSpec& spec, const std::filesystem::path& out_dir, const SweepOptions& options,
                               const SlurmOptions& slurm);

}  // namespace intentloop
