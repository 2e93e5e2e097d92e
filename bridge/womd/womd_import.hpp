#pragma once
// `intentloop import womd`: WOMD Scenario protos in TFRecord files into our
// dataset schema (bridge/data/DATASET.md), so eval, train, the baselines and
// every intent mode run on WOMD scenes (bridge/womd/WOMD.md says what goes where).

#include <cstddef>
#include <filesystem>
#include <optional>
#include <vector>

namespace intentloop::womd {

struct ImportOptions {
  /// labels.json of an `export womd` (our ids, labels and what WOMD's lanes do
  /// not hold); nullopt: the one beside the first file, if there is one.
  std::optional<std::filesystem::path> labels;
  bool use_labels = true;             ///< false: ignore any labels.json (import as foreign WOMD data).
  double neighbour_radius_m = 100.0;  ///< A sample's neighbours, as `record` cuts them.
  double sample_every_s = 1.0;        ///< Recorded as the dataset's sampling interval.
  bool progress = true;
};

struct ImportStats {
  std::size_t scenarios = 0, runs = 0, samples = 0, lanes = 0;
  std::filesystem::path labels;  ///< The labels used, empty without.
};

/// Reads every record of `files` (checking both CRCs of each), validates each
/// Scenario and writes one dataset at `output`, atomically. A scenario
/// becomes a run of its own (named "womd:<scenario_id>"), or with labels the
/// run and seed it was exported from. Throws std::runtime_error naming the
/// file, the record and the field for a truncated file, a CRC mismatch, a
/// record that is not a Scenario, or a scenario without tracks_to_predict,
/// 91 steps or a vehicle lane; nothing is written then.
ImportStats import_womd(const std::vector<std::filesystem::path>& files, const std::filesystem::path& output,
                        const ImportOptions& options = {});

}  // namespace intentloop::womd
