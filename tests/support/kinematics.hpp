#pragma once
// Speed, acceleration, jerk, curvature and yaw rates derived from a sequence
// of poses, and the check that they keep a manoeuvre's kinematic limits.

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "common/math_util.hpp"
#include "sim/traffic/maneuver.hpp"

namespace intentloop::test {

// Speed, acceleration, jerk, yaw rate, yaw acceleration and lateral
// acceleration derived from consecutive poses (positions and headings, not the
// profile's speeds), with the pose before the first one.
struct DerivedKinematics {
  double max_speed = 0, max_accel = 0, max_decel = 0, max_jerk = 0, max_yaw_rate = 0, max_yaw_accel = 0, max_lateral = 0;
};

inline DerivedKinematics derive(const std::vector<Pose>& poses, double step_s) {
  DerivedKinematics d;
  std::vector<double> speed, yaw_rate;
  for (std::size_t i = 1; i < poses.size(); ++i) {
    speed.push_back((poses[i].centre_m - poses[i - 1].centre_m).norm() / step_s);
    yaw_rate.push_back(angle_difference_rad(poses[i].heading_rad, poses[i - 1].heading_rad) / step_s);
  }
  std::vector<double> accel;
  for (std::size_t i = 0; i < speed.size(); ++i) {
    d.max_speed = std::max(d.max_speed, speed[i]);
    d.max_yaw_rate = std::max(d.max_yaw_rate, std::abs(yaw_rate[i]));
    d.max_lateral = std::max(d.max_lateral, speed[i] * std::abs(yaw_rate[i]));
    if (i == 0) continue;
    accel.push_back((speed[i] - speed[i - 1]) / step_s);
    d.max_accel = std::max(d.max_accel, accel.back());
    d.max_decel = std::max(d.max_decel, -accel.back());
    d.max_yaw_accel = std::max(d.max_yaw_accel, std::abs(yaw_rate[i] - yaw_rate[i - 1]) / step_s);
  }
  for (std::size_t i = 1; i < accel.size(); ++i) d.max_jerk = std::max(d.max_jerk, std::abs(accel[i] - accel[i - 1]) / step_s);
  return d;
}

inline void expect_within(const DerivedKinematics& d, const KinematicLimits& k) {
  // Finite differences of exact poses: a few per cent of discretisation.
  EXPECT_LE(d.max_speed, k.max_speed_mps * 1.02);
  EXPECT_LE(d.max_accel, k.max_accel_mps2 * 1.05 + 0.1);
  EXPECT_LE(d.max_decel, k.max_decel_mps2 * 1.05 + 0.1);
  EXPECT_LE(d.max_jerk, k.max_jerk_mps3 * 1.1 + 0.5);
  EXPECT_LE(d.max_yaw_rate, k.max_yaw_rate_rad_s * 1.05 + 0.02);
  EXPECT_LE(d.max_yaw_accel, k.max_yaw_accel_rad_s2 * 1.1 + 0.2);
  EXPECT_LE(d.max_lateral, k.max_lateral_accel_mps2 * 1.05 + 0.1);
}

}  // namespace intentloop::test
