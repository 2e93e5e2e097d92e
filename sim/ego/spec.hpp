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

struct EgoSpec {
  std::vector<std::string> route;  ///< Edges to drive, in order; or empty with from / to.
  std::string from, to;            ///< Origin and destination edges (SUMO routes between them).
  int route_line = 0;              ///< Line of `ego.route` or `ego.from` in the scenario, for errors.
  std::string vclass = "passenger";
  double depart_s = -1.0;          ///< When it enters; negative: at the end of the warm-up.
  double length_m = 4.5, width_m = 1.8;
  double lane_change_s = 3.0;      ///< How long one lane change takes.
  PlannerParams planner;
};

}  // namespace intentloop
