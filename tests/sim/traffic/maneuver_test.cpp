// Injected rule violations in real SUMO: each type's trajectory signature, the
// kinematic bounds of the scripted ones, the deviation label against a run
// without the violation, and the labels in recorded datasets.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <numbers>
#include <optional>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/traffic/maneuver.hpp"
#include "sim/record/record.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/traffic/violations/injector.hpp"
#include "sim/traffic/violations/kind.hpp"
#include "tests/support/nets.hpp"

#include "tests/support/kinematics.hpp"

namespace intentloop {
namespace {
using test::derive;
using test::expect_within;

TEST(Maneuver, ClothoidUturnHasContinuousCurvature) {
  const auto arc = uturn_path({0.0, 0.0}, 0.0, 10.0, 9.6, 6.0);
  const auto clothoid = uturn_path({0.0, 0.0}, 0.0, 10.0, 9.6, 6.0, 4.0);
  ASSERT_FALSE(clothoid.empty());
  // Both end 9.6 m to the left, heading back.
  EXPECT_NEAR(clothoid.back().y(), 9.6, 0.05);
  EXPECT_NEAR(arc.back().y(), 9.6, 0.05);
  // The half circle's curvature jumps from 0 to 1/4.8 between two points; the
  // clothoid's changes by at most its ramp (kappa / 4 m) times the spacing.
  auto largest_jump = [](const std::vector<Eigen::Vector2d>& path) {
    double largest = 0.0, previous = 0.0;
    for (std::size_t i = 1; i + 1 < path.size(); ++i) {
      const Eigen::Vector2d a = path[i] - path[i - 1], b = path[i + 1] - path[i];
      const double kappa = std::abs(angle_difference_rad(std::atan2(b.y(), b.x()), std::atan2(a.y(), a.x()))) / (0.5 * (a.norm() + b.norm()));
      if (i > 1) largest = std::max(largest, std::abs(kappa - previous));
      previous = kappa;
    }
    return largest;
  };
  EXPECT_GT(largest_jump(arc), 0.08);
  EXPECT_LT(largest_jump(clothoid), 0.03);
  EXPECT_GT(max_curvature_per_m(clothoid), max_curvature_per_m(arc));  // a tighter peak for the same offset
  // Transitions that alone would turn more than 180 degrees: no such turn.
  EXPECT_TRUE(uturn_path({0.0, 0.0}, 0.0, 10.0, 9.6, 6.0, 40.0).empty());
}

TEST(Maneuver, SpeedProfileKeepsEveryLimitOnAUturn) {
  const KinematicLimits k;
  const auto path = uturn_path({0.0, 0.0}, 0.3, 40.0, 10.0, 6.0, 5.0);
  const auto poses = drive_path(path, 13.0, 13.0, 6.0, k, 0.1);
  ASSERT_TRUE(poses);
  std::vector<Pose> all = {Pose{{0.0, 0.0}, 0.3, 13.0}, Pose{{-1.3 * std::cos(0.3), -1.3 * std::sin(0.3)}, 0.3, 13.0}};
  std::swap(all[0], all[1]);  // the vehicle cruised at 13 m/s before
  all.insert(all.end(), poses->begin(), poses->end());
  expect_within(derive(all, 0.1), k);
  EXPECT_NEAR(std::abs(angle_difference_rad(poses->back().heading_rad, 0.3)), std::numbers::pi, 1e-3);
  // Too short a lead-in to slow from 20 m/s: not drivable, rather than a jolt.
  EXPECT_FALSE(drive_path(uturn_path({0.0, 0.0}, 0.0, 5.0, 9.6, 6.0, 4.0), 20.0, 20.0, 6.0, k, 0.1));
  // Tighter than the turning radius: not drivable.
  EXPECT_FALSE(drive_path(uturn_path({0.0, 0.0}, 0.0, 30.0, 4.0, 6.0), 5.0, 5.0, 3.0, k, 0.1));
}

TEST(Maneuver, StopsAtTheEndOfAnOffsetPath) {
  const std::vector<Eigen::Vector2d> reference = {{0.0, 0.0}, {200.0, 0.0}};
  const auto path = offset_path(reference, 0.0, {{50.0, -10.0}, {6.0, -10.0}});
  ASSERT_FALSE(path.empty());
  EXPECT_NEAR(path.back().y(), -10.0, 1e-9);
  EXPECT_NEAR(path.back().x(), 56.0, 0.3);
  const KinematicLimits k;
  const auto poses = drive_path(path, 12.0, 12.0, 0.0, k, 0.1);
  ASSERT_TRUE(poses);
  EXPECT_NEAR(poses->back().speed_mps, 0.0, 1e-9);
  EXPECT_LT((poses->back().centre_m - path.back()).norm(), 1.0);
  std::vector<Pose> all = {Pose{{-1.2, 0.0}, 0.0, 12.0}, Pose{{0.0, 0.0}, 0.0, 12.0}};
  all.insert(all.end(), poses->begin(), poses->end());
  expect_within(derive(all, 0.1), k);
  EXPECT_TRUE(offset_path(reference, 0.0, {{250.0, -10.0}}).empty());  // longer than the reference
}

// The smoothed braking of a stop can leave speed over at the path's end; the
// vehicle, parked there afterwards, must not stop with a jolt (offroad
// violators did, at up to 22 m/s3 of jerk on Berlin).
TEST(Maneuver, AStopEndsStandingWithinTheJerkLimitFromAnySpeed) {
  const std::vector<Eigen::Vector2d> reference = {{0.0, 0.0}, {300.0, 0.0}};
  const KinematicLimits k;
  int stops = 0;
  for (double speed_mps = 2.0; speed_mps <= 16.0; speed_mps += 0.7) {
    // As the offroad violation sizes its pull-off: braking room, or the offset's.
    const double braking_m = speed_mps * speed_mps / (2.0 * 0.6 * k.max_decel_mps2) + 5.0;
    const double pull_m = std::max(offset_stretch_length_m(-9.0, speed_mps, k.max_lateral_accel_mps2), braking_m);
    for (double start_accel_mps2 : {-0.5, 0.0, 0.3, 0.55}) {
      const auto path = offset_path(reference, 0.0, {{pull_m, -9.0}, {6.0, -9.0}});
      const auto poses = drive_path(path, speed_mps, speed_mps, 0.0, k, 0.1, start_accel_mps2);
      if (!poses) continue;
      ++stops;
      SCOPED_TRACE("from " + std::to_string(speed_mps) + " m/s at " + std::to_string(start_accel_mps2) + " m/s2");
      EXPECT_NEAR(poses->back().speed_mps, 0.0, 1e-9);
      EXPECT_LT((poses->back().centre_m - path.back()).norm(), 1.0);
      std::vector<Pose> all = {Pose{{0.0, 0.0}, 0.0, speed_mps}};
      all.insert(all.end(), poses->begin(), poses->end());
      for (int parked = 0; parked < 5; ++parked) all.push_back(poses->back());
      const test::DerivedKinematics d = derive(all, 0.1);
      EXPECT_LE(d.max_jerk, k.max_jerk_mps3 * 1.1 + 0.5);  // the start's own acceleration aside, which derive() cannot see
    }
  }
  EXPECT_GT(stops, 40);
}
}  // namespace
}  // namespace intentloop
