#pragma once
// How fast the heading the bridge reports for a SUMO vehicle may turn
// (bridge/data/DATASET.md, "Headings").
//
// The body points from its centre towards its front (bridge/sumo/body_follower.hpp).
// That direction turns continuously; the reported heading follows it only as
// fast as a car turns: at most speed / its smallest turning radius (a
// standing car does not turn, whatever SUMO does with its front), at most
// the yaw rate that keeps the centre's lateral acceleration within a bound,
// and never more than a fixed step.

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/math_util.hpp"

namespace intentloop {

struct HeadingLimits {
  double max_lateral_accel_mps2 = 7.0;                  ///< Of the centre, yaw rate x speed.
  double max_step_rad = 9.0 * std::numbers::pi / 180.0;  ///< Per step, at any speed.
  double min_turn_radius_m = 3.5;                        ///< Of a passenger car's centre; 0: no bound.
};

/// The largest heading change in one step of `dt_s` for a vehicle whose front
/// moves at `front_speed_mps` and that drives at `drive_speed_mps`. The
/// centre, half a length behind the front, moves at up to front speed +
/// (length/2) x yaw rate, so the yaw rate w solves w (v + L w / 2) = a.
inline double max_heading_step_rad(double front_speed_mps, double length_m, double dt_s, double drive_speed_mps,
                                   const HeadingLimits& limits = {}) {
  const double v = std::max(0.0, front_speed_mps), a = limits.max_lateral_accel_mps2, l = std::max(length_m, 0.1);
  double yaw_rate = (-v + std::sqrt(v * v + 2.0 * l * a)) / l;
  if (limits.min_turn_radius_m > 0.0) yaw_rate = std::min(yaw_rate, std::max(0.0, drive_speed_mps) / limits.min_turn_radius_m);
  return std::min(yaw_rate * dt_s, limits.max_step_rad);
}

/// `previous_rad` moved towards `target_rad` by at most the step above.
inline double follow_heading_rad(double previous_rad, double target_rad, double front_speed_mps, double length_m, double dt_s,
                                 double drive_speed_mps, const HeadingLimits& limits = {}) {
  const double step = max_heading_step_rad(front_speed_mps, length_m, dt_s, drive_speed_mps, limits);
  const double change = angle_difference_rad(target_rad, previous_rad);
  return wrap_angle_rad(previous_rad + std::clamp(change, -step, step));
}

}  // namespace intentloop
