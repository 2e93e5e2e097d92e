// Corner speeds (sim/traffic/corner_speed.hpp): the curvature found in a lane's
// polyline, and SUMO's driver slowed by it on a real road whose second edge
// has a sharp kink just after the junction.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "common/math_util.hpp"
#include "sim/traffic/corner_speed.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {
constexpr double kPi = std::numbers::pi;

TEST(CornerSpeed, AKinkTurnsWithinOneBodyLengthAndASampledArcKeepsItsRadius) {
  const CornerSpeedOptions options;
  // A right angle: the whole turn within one body length.
  const auto kink = slow_corners({{0, 0}, {50, 0}, {50, 50}}, 30.0, options);
  ASSERT_EQ(kink.size(), 1u);
  EXPECT_DOUBLE_EQ(kink[0].arc_length_m, 50.0);
  EXPECT_NEAR(kink[0].radius_m, options.body_length_m / (kPi / 2), 1e-9);
  EXPECT_NEAR(kink[0].speed_mps, std::sqrt(options.max_lateral_accel_mps2 * kink[0].radius_m), 1e-9);

  // A quarter circle of 30 m sampled every degree (0.52 m): every corner a body
  // length from the end sees the arc's own radius, less by at most one
  // vertex's share of the body length (the window counts whole vertices).
  std::vector<Eigen::Vector2d> arc;
  for (int deg = 0; deg <= 90; ++deg) arc.emplace_back(30.0 * std::sin(deg * kPi / 180), 30.0 - 30.0 * std::cos(deg * kPi / 180));
  const double arc_speed_mps = std::sqrt(options.max_lateral_accel_mps2 * 30.0);
  const auto on_arc = slow_corners(arc, 2.0 * arc_speed_mps, options);
  ASSERT_GE(on_arc.size(), 85u);  // of 89 vertices: the last ones turn less than 2 degrees before the end
  for (const Corner& c : on_arc) {
    if (c.arc_length_m > 30.0 * kPi / 2 - options.body_length_m) break;
    const double spacing_m = 30.0 * kPi / 180;
    EXPECT_GE(c.radius_m, 30.0 * options.body_length_m / (options.body_length_m + spacing_m)) << "at " << c.arc_length_m << " m";
    EXPECT_LE(c.radius_m, 30.0 + 1e-6) << "at " << c.arc_length_m << " m";
  }
  // Not slow when the top speed is below the arc's.
  EXPECT_TRUE(slow_corners(arc, 0.9 * arc_speed_mps, options).empty());
  // A straight line and a bend below the minimum angle have no corner.
  EXPECT_TRUE(slow_corners({{0, 0}, {10, 0}, {20, 0}}, 30.0, options).empty());
  EXPECT_TRUE(slow_corners({{0, 0}, {10, 0}, {20, 0.3}}, 30.0, options).empty());
  EXPECT_EQ(slow_corners({{0, 0}, {10, 0}, {20, 0.3}}, 30.0, {.min_angle_deg = 1.0}).size(), 1u);
}
}  // namespace
}  // namespace intentloop
