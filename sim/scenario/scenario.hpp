#pragma once
// Scenario files (scenarios/*.yaml) and their compilation into SUMO inputs.
// The keys are documented in scenarios/README.md.

#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/ego/spec.hpp"
#include "sim/traffic/violations/spec.hpp"

namespace intentloop {

/// A malformed scenario. The message names the file, the line and the key.
class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct NetworkSpec {
  // Either generated with netgenerate ...
  std::string generate;  ///< "grid", "spider", "random", or "" when `file` is set.
  int size = 3;          ///< grid: junctions per direction; spider: arms; random: iterations.
  double block_length_m = 100.0;  ///< grid: street length; spider: ring spacing; random: minimum edge length.
  int circles = 3;       ///< spider: number of rings.
  int lanes = 1;
  std::string junction_type = "traffic_light";
  bool sidewalks = false;
  bool bike_lanes = false;
  bool crossings = false;
  int turn_lanes = 0;
  /// U-turn connections at junctions. false: none (a shipped net's are
  /// deleted, but at dead ends: sim/scenario/net_turnarounds.hpp). On by
  /// default: without them Berlin's drivers loop round blocks and jam.
  bool turnarounds = true;
  double speed_mps = 13.89;
  // ... or a .net.xml (resolved against the scenario's folder, $SUMO_HOME expanded).
  std::filesystem::path file;
  // netconvert enrichment of either.
  bool enrich_sidewalks = false;
  bool enrich_crossings = false;
  bool enrich_opposites = false;
  // Edge geometry's polyline vertices rounded into arcs before netconvert
  // builds the lanes (sim/scenario/net_fillet.hpp).
  bool fillet_corners = true;
  // Width of the crossing vehicle netconvert places internal junctions (a
  // left-turner's waiting point) for; netconvert's default is 1.8 m. A car
  // waits earlier where its front would stand in a foe's path there
  // (sim/scenario/net_wait_points.hpp).
  double internal_junction_vehicle_width_m = 3.0;
};

struct ClassDemand {
  double period_s = 0.0;  ///< Seconds between departures (randomTrips --period); 0: none.
  double min_distance_m = 0.0;  ///< randomTrips --min-distance; 0: its default.
  std::vector<std::filesystem::path> route_files;  ///< Instead of randomTrips.
  bool any() const { return period_s > 0.0 || !route_files.empty(); }
};

struct Scenario {
  std::filesystem::path source;  ///< The YAML file.
  std::string name;
  NetworkSpec network;
  ClassDemand vehicle, cyclist, pedestrian;
  double duration_s = 60.0;     ///< Simulated time from 0.
  double warmup_s = 10.0;       ///< No samples before this time.
  double step_length_s = 0.1;
  /// SUMO's lanechange.duration: a lane change moves sideways over this time
  /// instead of a whole lane within one step. 0 keeps SUMO's instantaneous changes.
  double lane_change_duration_s = 3.0;
  /// The lateral acceleration SUMO's drivers keep to through the corners of
  /// their lanes' polylines (sim/traffic/corner_speed.hpp). 0 lets SUMO take them at full speed.
  double corner_lateral_accel_mps2 = 4.0;
  std::uint64_t seed = 1;
  double sample_every_s = 1.0;  ///< Spacing of sample times.
  ViolationsSpec violations;    ///< Injected rule violations; none by default.
  std::optional<EgoSpec> ego;   ///< The vehicle our planner drives (`intentloop drive`); none by default.
};

/// Parses and validates a scenario file. Unknown keys and bad values are
/// ScenarioErrors naming the key and its line.
Scenario load_scenario(const std::filesystem::path& path);

/// A scenario compiled for one seed: everything `sumo -c` needs.
struct CompiledScenario {
  std::string name;
  std::string hash;                ///< Content hash of the scenario's inputs (16 hex digits).
  std::uint64_t seed = 0;
  std::filesystem::path dir;       ///< The cache folder of this scenario and seed.
  std::filesystem::path net_file;
  std::filesystem::path sumocfg;
  double duration_s = 0, warmup_s = 0, step_length_s = 0.1, sample_every_s = 1.0;
};

/// Builds the net (once per scenario) and the routes and sumocfg (once per seed)
/// into content-hashed folders under `cache_root`, reusing what exists. Tools
/// run without a shell; a failing tool's stderr is in the error. Each folder is
/// built in a temporary sibling and renamed into place, so a failure leaves no
/// half-built cache.
CompiledScenario build_scenario(const Scenario& scenario, std::uint64_t seed, const std::filesystem::path& cache_root);

/// "1-10", "3", "1,4,7-9" -> seeds. Throws std::invalid_argument naming the text.
std::vector<std::uint64_t> parse_seed_list(const std::string& text);

}  // namespace intentloop
