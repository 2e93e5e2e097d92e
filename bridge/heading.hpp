#pragma once
// The heading the bridge reports for a SUMO vehicle (bridge/DATASET.md,
// "Headings").
//
// SUMO's angle is the chord from the vehicle's back to its front position, each
// placed on its lane's polyline. Where the front enters or the back leaves a
// junction's internal lane the back is re-placed on another lane, and the angle
// jumps: by about 20 and 33 degrees on our nets, within one 0.1 s step, at any
// speed. No car turns like that, and the centre (front minus half a length
// along the heading) swings sideways with it. So the bridge follows SUMO's
// angle only as fast as a car could turn: the yaw rate that keeps the
// centre's lateral acceleration within a bound, and never more than a fixed
// step. Away from those jumps the two agree exactly.

#include <algorithm>
#include <cmath>
#include <numbers>

#include "predictor/math_util.hpp"

namespace intentloop {

struct HeadingLimits {
  double max_lateral_accel_mps2 = 7.0;                  ///< Of the centre, yaw rate x speed.
  double max_step_rad = 9.0 * std::numbers::pi / 180.0;  ///< Per step, at any speed (also when stopped).
};

/// The largest heading change in one step of `dt_s` for a vehicle whose front
/// moves at `front_speed_mps`. The centre, half a length behind the front,
/// moves at up to front speed + (length/2) x yaw rate, so the yaw rate w solves
/// w (v + L w / 2) = a.
inline double max_heading_step_rad(double front_speed_mps, double length_m, double dt_s, const HeadingLimits& limits = {}) {
  const double v = std::max(0.0, front_speed_mps), a = limits.max_lateral_accel_mps2, l = std::max(length_m, 0.1);
  const double yaw_rate = (-v + std::sqrt(v * v + 2.0 * l * a)) / l;
  return std::min(yaw_rate * dt_s, limits.max_step_rad);
}

/// `previous_rad` moved towards SUMO's `sumo_rad` by at most the step above.
inline double follow_heading_rad(double previous_rad, double sumo_rad, double front_speed_mps, double length_m, double dt_s,
                                 const HeadingLimits& limits = {}) {
  const double step = max_heading_step_rad(front_speed_mps, length_m, dt_s, limits);
  const double change = angle_difference_rad(sumo_rad, previous_rad);
  return wrap_angle_rad(previous_rad + std::clamp(change, -step, step));
}

}  // namespace intentloop
