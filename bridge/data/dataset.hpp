#pragma once
// Sample datasets in HDF5, schema in bridge/data/DATASET.md. Written incrementally
// to a temporary file and renamed into place on commit, so a failed or killed
// recording leaves no file behind.

#include <array>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bridge/data/sample_cutter.hpp"

namespace intentloop {

/// 2 added /events; 3 added the violation labels and deviation per sample and
/// /violations.
/// 4 labels samples by the violating behaviour itself (/violation_phases,
/// samples/violation_phase) and stores the signal states (/signal_links,
/// /signal_times, /signal_states).
/// 5 stores a sample's states only in its target's /agents row
/// (samples/agent_row), not twice.
/// 6 stores each agent's states once, in /states along its /tracks; an
/// /agents row is a step of a track (bridge/data/state_tracks.hpp).
/// 7 names each event's cause (events/cause) and flags the samples whose
/// target collided with no injected violator involved (samples/sumo_contact);
/// vehicle centres and headings are the pulled body's (bridge/sumo/body_follower.hpp).
/// Only this version is read.
inline constexpr int kDatasetSchemaVersion = 7;

/// One simulated run (a scenario at a seed) that samples came from.
struct DatasetRun {
  std::string scenario;       ///< Scenario name.
  std::string scenario_hash;  ///< Content hash of the compiled scenario (without the seed).
  std::uint64_t seed = 0;
  std::string net_file;       ///< The map the samples refer to, where it was recorded.
  std::string scenario_file;
  /// Content hash (common/content_hash.hpp) of the net, embedded in the
  /// dataset as /nets/<net_hash>. The writer fills it in from net_file.
  std::string net_hash;
};

/// A per-step event of a run (our own collision and off-road checks).
struct DatasetEvent {
  double time_s = 0.0;
  std::string type;   ///< "collision" or "offroad".
  std::string agent;
  std::string other;  ///< The other agent of a collision, "" otherwise.
  /// "violation" when the agent or the other one is an injected violator by
  /// then, "sumo" when neither is: SUMO's own model (bridge/data/DATASET.md).
  std::string cause;
};

/// An injected violation of a run.
struct DatasetViolation {
  std::string agent;
  ViolationType type = ViolationType::none;
  double start_s = 0.0;
  double end_s = 0.0;
  std::string detail;
  std::vector<PhaseSpan> phases;  ///< The behaviour that labels samples; empty if it never happened.
};

/// A run's signalled connections and their states at every sample time, so a
/// model sees the traffic lights its samples saw.
struct DatasetSignals {
  struct Link {
    std::string from_lane, to_lane;  ///< SUMO lane ids of the connection.
    std::string traffic_light;       ///< tlLogic id.
    int link_index = -1;             ///< Index into its state string.
  };
  std::vector<Link> links;           ///< The net's signalled connections, in file order.
  std::vector<double> times_s;       ///< Sample times.
  std::vector<char> states;          ///< times_s.size() x links.size(), SUMO's state letters (r, y, g, G, s, u, o, O).
};

struct DatasetMeta {
  double step_length_s = 0.1;
  double sample_every_s = 1.0;
  double neighbour_radius_m = 100.0;
};

class DatasetWriter {
 public:
  explicit DatasetWriter(std::filesystem::path destination, DatasetMeta meta);
  ~DatasetWriter();  ///< Without commit(): the temporary file is removed.
  DatasetWriter(const DatasetWriter&) = delete;
  DatasetWriter& operator=(const DatasetWriter&) = delete;

  /// Registers a run and embeds its net (read from run.net_file, once per
  /// distinct content); returns its index for write().
  std::uint16_t add_run(const DatasetRun& run);
  /// The same with the net's bytes given (a run copied from another dataset).
  std::uint16_t add_run(const DatasetRun& run, std::string net_bytes);
  void write(const std::vector<Sample>& samples, std::uint16_t run);
  std::size_t samples_written() const;
  /// Events are kept and written with the run table at commit.
  void add_events(const std::vector<DatasetEvent>& events, std::uint16_t run);
  /// Likewise the run's injected violations.
  void add_violations(const std::vector<DatasetViolation>& violations, std::uint16_t run);
  /// Likewise the run's signal states.
  void add_signals(const DatasetSignals& signals, std::uint16_t run);
  /// Writes the run table, closes the file and renames it onto the destination.
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct Dataset {
  DatasetMeta meta;
  std::vector<DatasetEvent> events;
  std::vector<std::uint16_t> event_run;
  std::vector<DatasetRun> runs;
  std::vector<Sample> samples;
  std::vector<std::uint16_t> sample_run;  ///< Run index of each sample.
  std::vector<DatasetViolation> violations;
  std::vector<std::uint16_t> violation_run;
  std::vector<DatasetSignals> signals;  ///< Per run (schema 4; empty before).
};

/// Reads a whole dataset. Throws std::runtime_error naming the file and the
/// object for a file that is not an intentloop dataset of a known schema.
/// `with_neighbours = false` skips the neighbour histories (most of the file).
Dataset read_dataset(const std::filesystem::path& path, bool with_neighbours = true);

struct DatasetSummary {
  std::size_t samples = 0;
  std::array<std::size_t, 3> samples_by_class{};
  std::vector<std::uint64_t> seeds;         ///< Distinct, ascending.
  std::vector<DatasetRun> runs;
  std::map<std::string, std::size_t> events_by_type;  ///< Per-step collision and off-road events.
  std::map<std::string, std::size_t> collisions_by_cause;  ///< Collision events: "violation", "sumo".
  std::size_t samples_with_sumo_contact = 0;               ///< samples/sumo_contact set.
  std::array<std::size_t, kViolationTypeCount> samples_by_violation{};  ///< By the label's ViolationType.
  std::array<std::size_t, kViolationPhaseCount> samples_by_phase{};     ///< By the label's ViolationPhase.
  std::array<std::size_t, kViolationTypeCount> violations_by_type{};    ///< Injected violations (/violations).
  int schema_version = 0;
};

/// The net embedded for a run (/nets/<run.net_hash>), checked against its
/// hash. Throws std::runtime_error naming the dataset and the hash when it is
/// missing or its bytes hash differently (a damaged or edited file).
std::string read_embedded_net(const std::filesystem::path& dataset, const DatasetRun& run);

/// Writes the runs of `inputs`, in order, into one dataset at `output`
/// (atomically), byte for byte what one recording of all of them gives: each
/// input's samples are written in their batches of one sample time, as record
/// writes them. Inputs must share the recording parameters.
void merge_datasets(const std::vector<std::filesystem::path>& inputs, const std::filesystem::path& output);

/// Counts without reading the trajectories.
DatasetSummary summarize_dataset(const std::filesystem::path& path);

}  // namespace intentloop
