#pragma once
// The `violations:` section of a scenario file: which rule violations to
// inject, how often, into which vehicles, and how they drive.

#include <algorithm>
#include <limits>
#include <string>
#include <vector>

#include "bridge/data/violation_label.hpp"
#include "sim/traffic/maneuver.hpp"

namespace intentloop {

/// Where a lane cut goes.
enum class LaneCutTarget : std::uint8_t { any, same_direction, oncoming };

struct ViolationSpec {
  ViolationType type = ViolationType::none;
  // The rate: exactly one of the two is positive.
  double fraction = 0.0;  ///< Of the vehicles that become eligible, drawn once per vehicle (seeded).
  double per_hour = 0.0;  ///< Or events per simulated hour (a seeded Poisson process).
  // Eligibility.
  double after_s = -1.0;            ///< Not before this time; negative: the scenario's warm-up.
  int min_lanes = 1;                ///< Vehicle lanes on the edge in the driving direction.
  double min_speed_limit_mps = 0.0;
  double max_speed_limit_mps = std::numeric_limits<double>::infinity();
  double min_speed_mps = 3.0;       ///< The vehicle's own speed.
  // Parameters of the type.
  int lanes = 2;                              ///< lane_cut: lane boundaries to cross.
  LaneCutTarget target = LaneCutTarget::any;  ///< lane_cut: a same-direction lane `lanes` over, or the oncoming lane.
  double hold_s = 1.5;                        ///< lane_cut (oncoming): time on the oncoming lane before cutting back.
  double clearance_m = 7.0;                   ///< offroad: from the stop to every vehicle lane's edge.
  double park_s = 120.0;                      ///< offroad: how long to stay parked, then it leaves the simulation; 0: to the end of the run.
  double over_limit_mps = 8.5;                ///< speeding: the speed aimed for above the limit.
  double duration_s = 12.0;                   ///< speeding: how long.
  double label_over_limit_mps = 4.0;          ///< speeding: samples are labelled where the speed exceeds the limit by this.
  double max_distance_m = 50.0;               ///< red_light: from the stop line when it starts.
  KinematicLimits limits;                     ///< illegal_uturn, lane_cut, offroad: the scripted driving.
};

/// A type's defaults, as a `violations:` entry without keys gets them.
ViolationSpec default_violation_spec(ViolationType type);

struct ViolationsSpec {
  std::vector<ViolationSpec> types;  ///< In the order of kInjectedViolations; absent types are not injected.
  bool any() const { return !types.empty(); }
};

/// Every rate × `scale` (fractions capped at 1); scale 0 injects nothing.
inline ViolationsSpec scaled(ViolationsSpec spec, double scale) {
  if (scale <= 0.0) return {};
  for (ViolationSpec& v : spec.types) {
    v.fraction = std::min(1.0, v.fraction * scale);
    v.per_hour *= scale;
  }
  return spec;
}

}  // namespace intentloop
