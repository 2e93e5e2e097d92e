// The bridge's body model and the nets' rounded corners (issue 32): the
// centre a vehicle reports bends no more than a car's would, whatever SUMO
// does with its front, and a rounded edge keeps its ends and loses its kinks.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <vector>

#include <pugixml.hpp>

#include "bridge/sumo/body_follower.hpp"
#include "bridge/sumo/front_correction.hpp"
#include "bridge/sumo/heading.hpp"
#include "sim/scenario/net_fillet.hpp"

namespace intentloop {
namespace {
constexpr double kDt = 0.1, kLength = 5.0;

// Largest lateral acceleration of a path sampled every kDt, by central
// differences over +-0.2 s (as tests/tools/smoothness.py measures it).
double largest_lateral_accel(const std::vector<Eigen::Vector2d>& path) {
  double largest = 0.0;
  for (std::size_t i = 2; i + 2 < path.size(); ++i) {
    const Eigen::Vector2d v = (path[i + 2] - path[i - 2]) / (4 * kDt);
    const Eigen::Vector2d a = (path[i + 2] - 2 * path[i] + path[i - 2]) / (4 * kDt * kDt);
    if (v.norm() > 2.0) largest = std::max(largest, std::abs(v.x() * a.y() - v.y() * a.x()) / v.norm());
  }
  return largest;
}

// A front driving at `speed` along a polyline with a 40 degree kink.
std::vector<Eigen::Vector2d> kinked_front_path(double speed_mps) {
  const double turn = 40.0 * std::numbers::pi / 180.0;
  std::vector<Eigen::Vector2d> path;
  for (int i = 0; i < 100; ++i) {
    const double s = speed_mps * kDt * i - 30.0;
    path.push_back(s < 0 ? Eigen::Vector2d(s, 0.0) : Eigen::Vector2d(s * std::cos(turn), s * std::sin(turn)));
  }
  return path;
}

TEST(BodyFollower, TheCentreRoundsAKinkTheFrontTakesAtSpeed) {
  const auto front = kinked_front_path(10.0);
  BodyFollower body;
  body.reset(front.front(), 0.0, kLength);
  std::vector<Eigen::Vector2d> centre;
  for (const auto& f : front) {
    body.pull(f, kLength);
    centre.push_back(body.centre_m());
    EXPECT_NEAR((f - body.centre_m()).norm(), 0.5 * kLength, 1e-9);
  }
  // The front's own path: v x turn over the 0.2 s half-window, 35 m/s2.
  EXPECT_GT(largest_lateral_accel(front), 30.0);
  // The centre turns over half a body length of travel instead: v^2 sin(turn) / (L/2) at most.
  EXPECT_LT(largest_lateral_accel(centre), 10.0 * 10.0 * std::sin(40.0 * std::numbers::pi / 180.0) / (0.5 * kLength));
  EXPECT_LT(largest_lateral_accel(centre), 0.5 * largest_lateral_accel(front));
}

TEST(BodyFollower, AStandingCarWhoseFrontSlidesSidewaysSlidesWithItAndDoesNotSpin) {
  // SUMO finishing a lane change at 0.5 m/s of lateral speed in a queue: the
  // bridge slides a standing body along (slide 1), so it ends in the lane SUMO
  // put it in; pulled (slide 0), it would stay turned across the old one.
  BodyFollower slid, pulled;
  Eigen::Vector2d front(0.0, 0.0);
  slid.reset(front, 0.0, kLength);
  pulled.reset(front, 0.0, kLength);
  double heading = 0.0;
  for (int i = 0; i < 64; ++i) {
    front.y() += 0.05;
    slid.pull(front, kLength, 1.0);
    pulled.pull(front, kLength, 0.0);
    heading = follow_heading_rad(heading, slid.heading_rad(front), 0.5, kLength, kDt, 0.0);
  }
  EXPECT_EQ(heading, 0.0);
  EXPECT_NEAR((slid.centre_m() - Eigen::Vector2d(-2.5, 3.2)).norm(), 0.0, 1e-9);
  EXPECT_NEAR(slid.heading_rad(front), 0.0, 1e-9);
  // Pulled along a tractrix: x = -(L/2) / cosh(3.2 m / (L/2)), the body turned by over 40 degrees.
  EXPECT_NEAR(pulled.centre_m().x(), -0.5 * kLength / std::cosh(3.2 / (0.5 * kLength)), 0.05);
  EXPECT_GT(std::abs(pulled.heading_rad(front)), 40.0 * std::numbers::pi / 180.0);
}

TEST(FrontCorrection, SumosJumpOfTheFrontIsWorkedOffAtARecoveryPaceAndSteadyMotionPassesUnchanged) {
  // 10 m/s along +x; at step 20 SUMO's front jumps 3 m back (a lane change
  // on a curved edge whose lanes differ in length), at step 60 2 m forward.
  FrontCorrection c;
  const double v = 10.0;
  Eigen::Vector2d raw(0.0, 0.0), last = raw, reported_last = raw;
  double largest_excess_m = 0.0;
  for (int i = 1; i <= 120; ++i) {
    raw.x() += v * kDt;
    if (i == 20) raw.x() -= 3.0;
    if (i == 60) raw.x() += 2.0;
    const Eigen::Vector2d reported = c.correct(raw, last, 0.0, v * kDt, kDt);
    if (i < 20) {
      EXPECT_EQ(reported, raw) << "no jump, no correction";
    }
    // The reported front moves as the speed says, give or take the recovery pace (1 m/s).
    largest_excess_m = std::max(largest_excess_m, (reported - reported_last - Eigen::Vector2d(v * kDt, 0.0)).norm());
    if (i == 20) {
      EXPECT_NEAR(c.offset_m().norm(), 3.0 - 0.1, 1e-9);
    }
    last = raw, reported_last = reported;
  }
  EXPECT_LE(largest_excess_m, 0.1 + 1e-9);
  EXPECT_EQ(c.offset_m(), Eigen::Vector2d::Zero()) << "back on SUMO's lane: 3 m and 2 m at 1 m/s";
  // A step within the bound is motion, not a jump; so is one that turns, however sharply (a U-turn's).
  FrontCorrection d;
  EXPECT_EQ(d.correct({1.4, 0.0}, {0.0, 0.0}, 0.0, 1.0, kDt), Eigen::Vector2d(1.4, 0.0));
  EXPECT_EQ(d.correct({0.0, 1.3}, {0.0, 0.0}, 0.0, 1.3, kDt), Eigen::Vector2d(0.0, 1.3));
  EXPECT_EQ(d.correct({-0.3, 0.0}, {0.0, 0.0}, 0.0, 0.3, kDt), Eigen::Vector2d(-0.3, 0.0));
}

}  // namespace
}  // namespace intentloop
