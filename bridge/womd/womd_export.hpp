#pragma once
// `intentloop export womd`: a recording as Waymo Open Motion Dataset
// Scenario protos in TFRecord files (bridge/womd/WOMD.md), one scenario per
// (run, sample time), so a WOMD-trained model runs on our labelled
// violations; the labels go in a side file keyed by scenario_id.

#include <cstddef>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace intentloop {
struct Dataset;
struct DatasetRun;
}  // namespace intentloop

namespace intentloop::womd {

struct ExportOptions {
  std::size_t shard_size = 1000;  ///< Scenarios per TFRecord file.
  double map_radius_m = 150.0;    ///< Lanes with a node this close to a track's position at t are exported.
  bool progress = true;
  int threads = 2;                ///< Scenes built at once (the output is the same for any number).
};

struct ExportStats {
  std::size_t scenarios = 0, tracks = 0, targets = 0, map_features = 0, shards = 0;
};

/// Writes DIR/womd.tfrecord-NNNNN-of-MMMMM and DIR/labels.json from the
/// dataset. Throws std::runtime_error naming the file on bad input; writes
/// each file whole or not at all.
ExportStats export_womd(const std::filesystem::path& dataset, const std::filesystem::path& out_dir, const ExportOptions& options = {});

/// A run imported from WOMD files without our labels is named "womd:" and
/// its scenario_id; its agents are named by their WOMD object ids.
inline constexpr std::string_view kWomdRunPrefix = "womd:";
bool is_womd_run(const DatasetRun& run);

/// The scenario_id of a run's scene at `time_s`: "<scenario>-seed<seed>-t<time
/// in tenths of a second>", or the WOMD scenario_id of an imported run.
std::string scenario_id(const DatasetRun& run, double time_s);

/// Each agent of each run by its WOMD object id (Track.id): its rank among
/// the run's agent ids, so an agent keeps its id in every scene; an imported
/// run's agents keep theirs. By run, from one pass over the samples. Throws
/// naming the run and the agent when an imported run's agent id is not a number.
using ObjectIds = std::map<std::string, int>;
std::vector<ObjectIds> object_ids(const Dataset& ds);

}  // namespace intentloop::womd
