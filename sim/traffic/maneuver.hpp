#pragma once
// Scripted driving for injected violations: a geometric path, a speed profile
// that keeps to kinematic limits, and the poses at every simulation step.
//
// The speed profile is the usual one for a path with curvature: the speed at
// each point is capped by the lateral-acceleration and yaw-rate limits, then
// a forward pass applies the acceleration limit and a backward pass the
// deceleration limit. So speed, yaw rate and lateral acceleration stay bounded
// and the heading is continuous along the whole manoeuvre.

#include <Eigen/Core>

#include <optional>
#include <vector>

namespace intentloop {

struct KinematicLimits {
  double max_speed_mps = 40.0;
  double max_accel_mps2 = 3.0;
  double max_decel_mps2 = 4.5;
  double max_lateral_accel_mps2 = 4.0;
  double max_yaw_rate_rad_s = 0.8;
  double min_turn_radius_m = 4.5;  ///< Tighter curves than this are not drivable.
  double max_yaw_accel_rad_s2 = 1.9;  ///< nuPlan's comfort bound on yaw acceleration.
  double max_jerk_mps3 = 4.0;         ///< Longitudinal; nuPlan's comfort bound is 4.13.
};

/// A vehicle's centre, heading (math convention) and speed at one step.
struct Pose {
  Eigen::Vector2d centre_m = Eigen::Vector2d::Zero();
  double heading_rad = 0.0;
  double speed_mps = 0.0;
};

/// Spacing of the points that path builders emit.
inline constexpr double kPathSpacing_m = 0.25;

/// Drives `path` (points at most a few metres apart, the first at the vehicle)
/// starting at `start_speed_mps` and `start_accel_mps2`, cruising at no more
/// than `cruise_speed_mps` and arriving at no more than `end_speed_mps`.
/// Returns the pose after each step of `step_s`, the last one at the path's
/// end; nullopt when the path is not drivable within `limits` from that start
/// (too tight a curve, or too little room to slow down for it).
///
/// Speed is capped by lateral acceleration, yaw rate and yaw acceleration
/// (v^2 |dkappa/ds|), then limited by acceleration forwards and deceleration
/// backwards; the step-wise acceleration is then smoothed so that its changes
/// keep to `max_jerk_mps3`. When the smoothing carries the speed over a cap,
/// the caps are tightened and the profile made again.
std::optional<std::vector<Pose>> drive_path(const std::vector<Eigen::Vector2d>& path, double start_speed_mps,
                                            double cruise_speed_mps, double end_speed_mps, const KinematicLimits& limits,
                                            double step_s, double start_accel_mps2 = 0.0);

/// A U-turn to the left: `lead_in_m` straight along `heading_rad`, then a turn
/// of 180 degrees whose curvature rises linearly from 0 over `transition_m`
/// (a clothoid), holds, and falls back to 0 over `transition_m`, sized so that
/// the vehicle ends `lateral_offset_m` to the left; then `lead_out_m` straight
/// back. `transition_m` = 0 gives a half circle. Empty when no such turn
/// exists (the transitions alone turn more than 180 degrees).
std::vector<Eigen::Vector2d> uturn_path(const Eigen::Vector2d& start_m, double heading_rad, double lead_in_m,
                                        double lateral_offset_m, double lead_out_m, double transition_m = 0.0);

/// The largest curvature of a path (1/m), from its points' tangents.
double max_curvature_per_m(const std::vector<Eigen::Vector2d>& path);

/// One stretch of a lateral-offset profile: over `length_m` the offset moves
/// to `offset_m` (positive left) along a smootherstep (6u^5 - 15u^4 + 10u^3),
/// so slope and curvature are zero where stretches meet.
struct OffsetStretch {
  double length_m = 0.0;
  double offset_m = 0.0;
};

/// The polyline `reference` (a lane centreline ahead of the vehicle) shifted
/// sideways: starting `start_offset_m` from it and following `stretches`.
/// Empty when the reference is shorter than the stretches.
std::vector<Eigen::Vector2d> offset_path(const std::vector<Eigen::Vector2d>& reference, double start_offset_m,
                                         const std::vector<OffsetStretch>& stretches);

/// The shortest stretch that moves `offset_m` sideways at `speed_mps` within
/// `max_lateral_accel_mps2` (smootherstep: a = v^2 |d| 10 / (sqrt(3) L^2)),
/// with a margin for the path's own curvature.
double offset_stretch_length_m(double offset_m, double speed_mps, double max_lateral_accel_mps2);

}  // namespace intentloop
