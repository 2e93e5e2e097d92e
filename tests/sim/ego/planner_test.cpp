// The ego's planner and the closed-loop metrics on hand-built fixtures: IDM,
// the jerk-bounded stop, the conflict check, collisions and their fault, TTC,
// comfort, hard brakes, false alarms and the combined score.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <sstream>

#include "bridge/sumo/process.hpp"

#include "sim/ego/closed_loop_metrics.hpp"
#include "sim/ego/oracle.hpp"
#include "sim/ego/planner.hpp"

#include "tests/support/ego_fixtures.hpp"

namespace intentloop {
namespace {

using test::ego_at;
using test::straight_path;
// A straight road along +x, 300 m, limit 13.89 m/s.

// An agent whose single mode (probability p) moves from `from` at `velocity`.
PredictedAgent moving_agent(const std::string& id, Eigen::Vector2d from, Eigen::Vector2d velocity, double p = 1.0) {
  PredictedAgent a;
  a.id = id;
  a.heading_rad = std::atan2(velocity.y(), velocity.x());
  Trajectory t;
  for (std::size_t k = 0; k < kFutureSteps; ++k) t.xy[k] = from + velocity * (0.1 * static_cast<double>(k + 1));
  t.score = p;
  a.prediction.modes = {t};
  return a;
}

TEST(Planner, IdmAcceleratesOnAFreeRoadAndBrakesForAStoppedLeader) {
  const PlannerParams p;
  EXPECT_NEAR(idm_accel_mps2(p, 0.0, 13.89, std::nullopt), p.max_accel_mps2, 1e-12);
  EXPECT_NEAR(idm_accel_mps2(p, 13.89, 13.89, std::nullopt), 0.0, 1e-12);
  EXPECT_LT(idm_accel_mps2(p, 10.0, 13.89, Obstacle{15.0, 0.0, "stop line"}), -p.comfortable_decel_mps2);
  // Following at the wanted gap at the same speed: about balanced against the free term.
  const double v = 10.0, gap = p.min_gap_m + v * p.time_headway_s;
  EXPECT_NEAR(idm_accel_mps2(p, v, 1e9, Obstacle{gap, v, "leader"}), 0.0, 1e-9);
}

// A road along +x to x = 40 m, then a quarter circle of radius 10 m to the
// left, then north, sampled every metre as a route's lane nodes are.
EgoPath path_with_bend(double start_s_m) {
  std::vector<EgoPath::Point> points;
  double s = start_s_m;
  auto add = [&](Eigen::Vector2d xy) {
    if (!points.empty()) s += (xy - points.back().xy).norm();
    points.push_back({xy, s, 13.89});
  };
  for (int x = 0; x <= 40; ++x) add({static_cast<double>(x), 0.0});
  for (int k = 1; k <= 16; ++k) {
    const double a = 0.5 * std::numbers::pi * k / 16.0;
    add({40.0 + 10.0 * std::sin(a), 10.0 - 10.0 * std::cos(a)});
  }
  for (int y = 11; y <= 60; ++y) add({50.0, static_cast<double>(y)});
  return EgoPath(points);
}

TEST(Planner, TheDesiredSpeedSlowsForACornerAheadAsSumosDriversDo) {
  PlannerParams p;
  const double corner_mps = std::sqrt(p.corner_lateral_accel_mps2 * 10.0);  // 6.3 m/s, within the arc's sampling
  // In the bend: about the corner's speed (the radius is estimated over half a body).
  const double in_bend = desired_speed_mps(path_with_bend(-45.0), p);
  EXPECT_NEAR(in_bend, corner_mps, 0.15 * corner_mps);
  // 30 m before it: what still slows to it at the comfortable deceleration.
  const double before = desired_speed_mps(path_with_bend(-10.0), p);
  EXPECT_NEAR(before, std::sqrt(corner_mps * corner_mps + 2.0 * p.comfortable_decel_mps2 * 30.0), 0.6);
  EXPECT_LT(before, 13.89);
  // Past it, and with the rule off, the limit again.
  EXPECT_DOUBLE_EQ(desired_speed_mps(path_with_bend(-70.0), p), 13.89);
  p.corner_lateral_accel_mps2 = 0.0;
  EXPECT_DOUBLE_EQ(desired_speed_mps(path_with_bend(-45.0), p), 13.89);
}

TEST(Planner, StopsShortOfAStopLineWithinItsDecelerationAndJerkBounds) {
  PlannerParams p;
  const EgoPath path = straight_path();
  EgoKinematics e = ego_at(0.0, 13.0);
  const double line_x = 80.0;
  double min_accel = 0.0, max_jerk = 0.0;
  for (int k = 0; k < 400; ++k) {
    const Obstacle line{line_x - (e.centre_m.x() + 0.5 * e.length_m), 0.0, "red light"};
    const EgoCommand c = plan_tick(path, e, line, {}, p);
    max_jerk = std::max(max_jerk, std::abs(c.accel_mps2 - e.accel_mps2) / kStepLength_s);
    min_accel = std::min(min_accel, c.accel_mps2);
    e.centre_m.x() += 0.5 * (e.speed_mps + c.speed_mps) * kStepLength_s;
    e.speed_mps = c.speed_mps;
    e.accel_mps2 = c.accel_mps2;
  }
  EXPECT_LT(e.speed_mps, 0.05);
  EXPECT_LT(e.centre_m.x() + 0.5 * e.length_m, line_x) << "the front passed the line";
  EXPECT_GT(e.centre_m.x() + 0.5 * e.length_m, line_x - 3.0 * p.min_gap_m) << "stopped far too early";
  EXPECT_GE(min_accel, -p.max_decel_mps2 - 1e-9);
  EXPECT_LE(max_jerk, p.max_jerk_mps3 + 1e-9);
}

TEST(Planner, FindsTheFirstConflictAndIgnoresUnlikelyOrMistimedModes) {
  const PlannerParams p;
  const EgoPath path = straight_path();
  const EgoKinematics ego = ego_at(0.0, 10.0);
  const std::vector<PlannedPose> plan = plan_poses(path, ego, 0.0, p);
  ASSERT_EQ(plan.size(), 80u);
  EXPECT_NEAR(plan[49].centre_m.x(), 50.0, 1e-9);
  // Crosses x = 40 from the south at 5 m/s, on the line y = 0 at t = 4 s: the ego is there then.
  const PredictedAgent crossing = moving_agent("crosser", {40.0, -20.0}, {0.0, 5.0});
  const auto c = first_conflict(plan, ego, {crossing}, p);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->agent, "crosser");
  const double t_s = 0.1 * (c->step + 1);
  EXPECT_GT(t_s, 3.0);
  EXPECT_LT(t_s, 4.0);
  EXPECT_NEAR(c->ego_s_m, 10.0 * t_s, 1e-9);
  // The same crossing 4 s later: the ego has passed by then.
  EXPECT_FALSE(first_conflict(plan, ego, {moving_agent("late", {40.0, -40.0}, {0.0, 5.0})}, p).has_value());
  // Unlikely modes do not count.
  EXPECT_FALSE(first_conflict(plan, ego, {moving_agent("unlikely", {40.0, -20.0}, {0.0, 5.0}, 0.05)}, p).has_value());
  // Of two, the earlier wins.
  const auto both = first_conflict(plan, ego, {crossing, moving_agent("early", {20.0, -10.0}, {0.0, 5.0})}, p);
  ASSERT_TRUE(both.has_value());
  EXPECT_EQ(both->agent, "early");
}

TEST(Planner, BrakesForAPredictedConflictAndNotWithoutOne) {
  const PlannerParams p;
  const EgoPath path = straight_path();
  const EgoKinematics ego = ego_at(0.0, 10.0);
  const EgoCommand free = plan_tick(path, ego, std::nullopt, {}, p);
  EXPECT_FALSE(free.braking_for_conflict);
  EXPECT_GE(free.accel_mps2, 0.0);
  const EgoCommand brake = plan_tick(path, ego, std::nullopt, {moving_agent("crosser", {30.0, -15.0}, {0.0, 5.0})}, p);
  EXPECT_TRUE(brake.braking_for_conflict);
  EXPECT_LT(brake.accel_mps2, 0.0);
  EXPECT_NEAR(brake.accel_mps2, -p.max_jerk_mps3 * kStepLength_s, 1e-9) << "the first tick of braking is jerk-bounded";
}
}  // namespace
}  // namespace intentloop
