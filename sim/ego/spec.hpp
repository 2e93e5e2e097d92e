#pragma once
// The `ego:` section of a scenario (scenarios/README.md): the vehicle our
// planner drives, its route and its planner's constants.

#include <optional>
#include <string>
#include <vector>

#include "sim/ego/planner.hpp"

namespace intentloop {

/// The SUMO id of the ego.
inline constexpr const char* kEgoId = "ego";

/// The SUMO id of the vehicle a cut-in event adds.
inline constexpr const char* kCutInId = "cut_in";

/// A stress event aimed at the ego: a vehicle of its own, started in the
/// leftmost lane of the ego's first edge after the ego, overtakes it and cuts
/// into its lane (the lane_cut manoeuvre, sim/traffic/violations/VIOLATIONS.md) once
/// it is between min_gap and max_gap ahead.
struct CutInSpec {
  std::vector<std::string> edges;  ///< The cutter's route; default: the ego's first two edges.
  double depart_after_ego_s = 4.0;
  double after_s = 0.0;     ///< Not before this time (s); negative: as soon as the gap is right.
  double min_gap_m = 3.0;   ///< Bumper to bumper ahead of the ego, at the start of the cut.
  double max_gap_m = 15.0;
  double min_ego_speed_mps = 3.0;
  double min_speed_mps = 5.0;  ///< Of the vehicle that cuts in (a lane cut's own minimum).
  double window_s = 10.0;   ///< The event's metrics cover this long from its start.
};

/// A stress event that turns one of the scenario's violations on a vehicle
/// chosen for the ego: `oncoming_uturn` (an oncoming vehicle between
/// min_distance and max_distance ahead makes an illegal U-turn across the
/// ego's path) or `red_light_runner` (while the ego's light is green and its
/// stop line between min_distance and max_distance ahead, a vehicle that has
/// red at the same junction runs it).
struct AimedEventSpec {
  double after_s = 0.0;        ///< Not before this time (s).
  double min_distance_m = 0.0;
  double max_distance_m = 0.0;
  double window_s = 10.0;      ///< The event's metrics cover this long from its start.
};

/// The SUMO id of the pedestrian a jaywalker event adds.
inline constexpr const char* kJaywalkerId = "jaywalker";

/// A stress event aimed at the ego: a pedestrian of its own steps off the kerb
/// mid-block (at least 10 m from the lane's end, so away from any crossing),
/// `distance` ahead of the ego along its lane, and walks straight across the
/// ego's lane at `speed` until it is `beyond` past the lane's far edge; then it
/// leaves the simulation.
struct JaywalkerSpec {
  double after_s = 0.0;            ///< Not before this time (s).
  double distance_m = 30.0;        ///< Ahead of the ego's centre along its lane, where it steps out.
  double speed_mps = 1.4;          ///< A walking pace, its kinematic limit.
  double beyond_m = 3.5;           ///< How far past the ego's lane it walks.
  double min_ego_speed_mps = 5.0;
  double window_s = 10.0;          ///< The event's metrics cover this long from its start.
};

struct EgoSpec {
  std::vector<std::string> route;  ///< Edges to drive, in order; or empty with from / to.
  std::string from, to;            ///< Origin and destination edges (SUMO routes between them).
  int route_line = 0;              ///< Line of `ego.route` or `ego.from` in the scenario, for errors.
  std::string vclass = "passenger";
  double depart_s = -1.0;          ///< When it enters; negative: at the end of the warm-up.
  double length_m = 4.5, width_m = 1.8;
  double lane_change_s = 3.0;      ///< How long one lane change takes.
  PlannerParams planner;
  std::optional<CutInSpec> cut_in;  ///< `ego.events.cut_in`.
  std::optional<AimedEventSpec> oncoming_uturn, red_light_runner;  ///< `ego.events.*`.
  std::optional<JaywalkerSpec> jaywalker;                          ///< `ego.events.jaywalker`.
};

}  // namespace intentloop
