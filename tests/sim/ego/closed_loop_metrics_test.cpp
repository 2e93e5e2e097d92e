// The ego's planner and the closed-loop metrics on hand-built fixtures: IDM,
// the jerk-bounded stop, the conflict check, collisions and their fault, TTC,
// comfort, hard brakes, false alarms and the combined score.

#include <gtest/gtest.h>

#include <cmath>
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

EgoStep ego_step(double t, double x, double speed, double heading = 0.0) {
  EgoStep e;
  e.time_s = t;
  e.centre_m = {x, 0.0};
  e.heading_rad = heading;
  e.speed_mps = speed;
  return e;
}

OtherStep other(const std::string& id, double x, double y, double speed, double heading = 0.0) {
  OtherStep o;
  o.id = id;
  o.centre_m = {x, y};
  o.speed_mps = speed;
  o.heading_rad = heading;
  return o;
}

TEST(ClosedLoopMetrics, CollisionsAreCountedOnceAndBlamedAsNuplanDoes) {
  // Ego at 10 m/s runs into a stopped car: at fault, once over three overlapping frames.
  std::vector<EgoStep> ego;
  std::vector<std::vector<OtherStep>> others;
  for (int i = 0; i < 5; ++i) {
    ego.push_back(ego_step(0.1 * i, 10.0 + 1.0 * i, 10.0));
    others.push_back({other("parked", 17.0, 0.0, 0.0)});
  }
  auto c = find_collisions(ego, others);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, CollisionKind::stopped_track);
  EXPECT_TRUE(c[0].at_fault);
  EXPECT_NEAR(c[0].time_s, 0.3, 1e-9);
  // The record keeps the ego's speed, and no one had to yield on a straight road.
  EXPECT_DOUBLE_EQ(c[0].ego_speed_mps, 10.0);
  EXPECT_FALSE(c[0].other_had_to_yield);
  // A car running into the stopped ego from behind: not the ego's fault.
  c = find_collisions({ego_step(0.0, 0.0, 0.0)}, {{other("rear", -4.0, 0.0, 5.0)}});
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, CollisionKind::ego_stopped);
  EXPECT_FALSE(c[0].at_fault);
  // Moving ego hit from behind by a faster car: active_rear, not at fault.
  c = find_collisions({ego_step(0.0, 0.0, 5.0)}, {{other("rear", -4.0, 0.0, 8.0)}});
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, CollisionKind::active_rear);
  EXPECT_FALSE(c[0].at_fault);
  // Side contact: at fault only while the ego changes lanes.
  EgoStep side = ego_step(0.0, 0.0, 5.0);
  c = find_collisions({side}, {{other("side", 0.0, 1.7, 5.0)}});
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, CollisionKind::active_lateral);
  EXPECT_FALSE(c[0].at_fault);
  side.changing_lane = true;
  EXPECT_TRUE(find_collisions({side}, {{other("side", 0.0, 1.7, 5.0)}}).at(0).at_fault);
  // Apart: none.
  EXPECT_TRUE(find_collisions({ego_step(0.0, 0.0, 5.0)}, {{other("far", 0.0, 4.0, 5.0)}}).empty());
  // A moving car that had to yield to the ego comes into its front: its fault, not the ego's; standing, still the ego's.
  OtherStep crosser = other("crosser", 4.0, 0.0, 5.0);
  crosser.yields_to_ego = true;
  c = find_collisions({ego_step(0.0, 0.0, 5.0)}, {{crosser}});
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, CollisionKind::active_front);
  EXPECT_FALSE(c[0].at_fault);
  EXPECT_TRUE(c[0].other_had_to_yield);
  crosser.speed_mps = 0.0;
  EXPECT_TRUE(find_collisions({ego_step(0.0, 0.0, 5.0)}, {{crosser}}).at(0).at_fault);
}

TEST(ClosedLoopMetrics, TimeToCollisionIsTheGapOverTheClosingSpeedForTracksAhead) {
  // Ego at 10 m/s, a car 30 m ahead (centre to centre) at 4 m/s: boxes meet when the gap
  // of 30 - 4.5 = 25.5 m closes at 6 m/s, 4.25 s; the 0.1 s steps give 4.3 s.
  const auto ttc = time_to_collision_s(ego_step(0.0, 0.0, 10.0), {other("ahead", 30.0, 0.0, 4.0)});
  ASSERT_TRUE(ttc.has_value());
  EXPECT_NEAR(*ttc, 4.3, 1e-9);
  // Behind the ego, or beside it while it keeps its lane: not counted.
  EXPECT_FALSE(time_to_collision_s(ego_step(0.0, 0.0, 10.0), {other("behind", -10.0, 0.0, 15.0)}).has_value());
  // Faster and ahead: never meets.
  EXPECT_FALSE(time_to_collision_s(ego_step(0.0, 0.0, 10.0), {other("away", 20.0, 0.0, 12.0)}).has_value());
  // A stopped ego has none.
  EXPECT_FALSE(time_to_collision_s(ego_step(0.0, 0.0, 0.0), {other("ahead", 10.0, 0.0, 0.0)}).has_value());
}

// scipy.signal.savgol_filter, in Debian's Python, is the reference for our filter.
TEST(ClosedLoopMetrics, SavitzkyGolayMatchesScipysOnTheWindowsComfortUses) {
  std::vector<double> y;
  for (int i = 0; i < 60; ++i) y.push_back(std::sin(0.21 * i) + (i >= 30 ? -3.0 : 0.0) + 0.01 * i * i);
  std::ostringstream values;
  for (const double v : y) values << v << ',';
  for (const auto& [window, poly, deriv] : {std::tuple{8, 2, 0}, std::tuple{15, 2, 1}, std::tuple{15, 3, 2}, std::tuple{5, 2, 1}}) {
    const std::string code = "from scipy.signal import savgol_filter; y=[" + values.str() + "]; print(' '.join(repr(float(v)) for v in "
                             "savgol_filter(y, " + std::to_string(window) + ", " + std::to_string(poly) + ", deriv=" +
                             std::to_string(deriv) + ", delta=0.1, mode='interp')))";
    const ProcessResult r = run_process({"/usr/bin/python3", "-c", code});
    std::istringstream in(r.stdout_text);
    // The printed inputs carry 6 digits: filter the same rounded values.
    std::vector<double> rounded;
    for (std::istringstream v(values.str()); v.good();) {
      std::string cell;
      if (std::getline(v, cell, ',') && !cell.empty()) rounded.push_back(std::stod(cell));
    }
    const std::vector<double> ours = savitzky_golay(rounded, window, poly, deriv, 0.1);
    for (std::size_t i = 0; i < ours.size(); ++i) {
      double theirs = 0.0;
      ASSERT_TRUE(in >> theirs) << "scipy printed too few values: " << r.stdout_text << r.stderr_text;
      EXPECT_NEAR(ours[i], theirs, 1e-6 * std::max(1.0, std::abs(theirs))) << "window " << window << " deriv " << deriv << " at " << i;
    }
  }
  EXPECT_THROW(savitzky_golay({1.0, 2.0}, 15, 2, 1, 0.1), std::invalid_argument);
}

TEST(ClosedLoopMetrics, LivenessCountsFreeStandingJunctionStandstillsAndDeadlocks) {
  std::vector<LivenessTick> ticks;
  for (int i = 0; i < 300; ++i) {
    LivenessTick k;
    k.time_s = 0.1 * i;
    k.speed_mps = i < 50 ? 5.0 : 0.0;             // stands from 5 s on
    k.junction = i >= 50 && i < 200 ? "J1" : "";  // 15 s of it inside J1
    k.way_free = i < 250;                          // a red light from 25 s
    if (i >= 60 && i < 180) {                      // 12 s braking for veh1, which stands from 7 s
      k.braking_for = "veh1";
      k.braking_for_speed_mps = i < 70 ? 2.0 : 0.0;
    }
    ticks.push_back(k);
  }
  const Liveness live = liveness_of(ticks);
  EXPECT_NEAR(live.standing_free_s, 20.0, 1e-9);  // 5 s .. 25 s
  EXPECT_NEAR(live.longest_junction_standstill_s, 15.0, 1e-9);
  EXPECT_EQ(live.longest_standstill_junction, "J1");
  ASSERT_EQ(live.deadlocks.size(), 1u);  // 7 s .. 18 s: 11 s, both standing
  EXPECT_NEAR(live.deadlocks[0].start_s, 7.0, 1e-9);
  EXPECT_NEAR(live.deadlocks[0].end_s, 18.0, 1e-9);
  EXPECT_EQ(live.deadlocks[0].agent, "veh1");
  EXPECT_EQ(live.deadlocks[0].junction, "J1");
  // A planner that brakes for veh1 only every other tick still waits for it.
  std::vector<LivenessTick> flicker = ticks;
  for (std::size_t i = 0; i < flicker.size(); ++i) {
    if (i % 2 == 1) flicker[i].braking_for.clear();
  }
  ASSERT_EQ(liveness_of(flicker).deadlocks.size(), 1u);
  EXPECT_NEAR(liveness_of(flicker).deadlocks[0].start_s, 7.0, 1e-9);
  // Nine seconds of it is no deadlock.
  for (LivenessTick& k : ticks) {
    if (k.time_s >= 16.0 - 1e-9) k.braking_for.clear();
  }
  EXPECT_TRUE(liveness_of(ticks).deadlocks.empty());
}

TEST(ClosedLoopMetrics, ComfortHardBrakesAndSpeedLimit) {
  std::vector<EgoStep> smooth, jolt;
  for (int i = 0; i < 100; ++i) {
    const double t = 0.1 * i;
    smooth.push_back(ego_step(t, 0.0, 3.0 + 1.0 * t));  // 1 m/s^2, no jerk, under the limit
    jolt.push_back(ego_step(t, 0.0, i < 50 ? 10.0 : std::max(0.0, 10.0 - 6.0 * (t - 5.0))));  // -6 m/s^2 at once
  }
  const ComfortResult ok = comfort_of(smooth);
  EXPECT_TRUE(ok.comfortable) << ok.worst;
  EXPECT_NEAR(ok.max_lon_accel_mps2, 1.0, 1e-9);
  const ComfortResult bad = comfort_of(jolt);
  EXPECT_FALSE(bad.comfortable);
  EXPECT_NE(bad.worst.find("lon_accel"), std::string::npos) << bad.worst;
  EXPECT_EQ(count_hard_brakes(smooth), 0);
  EXPECT_EQ(count_hard_brakes(jolt), 1);
  // Over the limit by the reference over-speed for half the run: compliance 0.5.
  std::vector<EgoStep> fast = smooth;
  for (std::size_t i = 0; i < fast.size(); ++i) fast[i].speed_mps = fast[i].speed_limit_mps + (i % 2 == 0 ? 2.23 : 0.0);
  EXPECT_NEAR(speed_limit_compliance(fast), 0.5, 1e-9);
  EXPECT_EQ(speed_limit_compliance(smooth), 1.0);
}

TEST(ClosedLoopMetrics, DrivingAgainstTheLaneCostsHalfThenAll) {
  std::vector<EgoStep> back;
  for (int i = 0; i < 30; ++i) back.push_back(ego_step(0.1 * i, -3.0 * 0.1 * i, 3.0, 0.0));  // backwards at 3 m/s
  EXPECT_EQ(driving_direction_compliance(back), 0.5);
  for (int i = 0; i < 30; ++i) back[static_cast<std::size_t>(i)].centre_m.x() = -8.0 * 0.1 * i;
  EXPECT_EQ(driving_direction_compliance(back), 0.0);
  for (int i = 0; i < 30; ++i) back[static_cast<std::size_t>(i)].centre_m.x() = 8.0 * 0.1 * i;
  EXPECT_EQ(driving_direction_compliance(back), 1.0);
}

TEST(ClosedLoopMetrics, ABrakeForAConflictThatDidNotComeIsAFalseAlarm) {
  const PlannerParams p;
  ConflictBrake brake;
  brake.ego = ego_at(0.0, 10.0);
  brake.plan = plan_poses(straight_path(), brake.ego, 0.0, p);
  brake.agent = "crosser";
  // Predicted to cross at x = 40 at 4 s; in truth it crossed (true alarm) or stopped at the kerb (false alarm).
  std::vector<std::optional<OtherStep>> crossed, stopped;
  for (int k = 0; k < kFutureSteps; ++k) {
    const double t = 0.1 * (k + 1);
    crossed.push_back(other("crosser", 40.0, -20.0 + 5.0 * t, 5.0, M_PI / 2));
    stopped.push_back(other("crosser", 40.0, std::min(-20.0 + 5.0 * t, -6.0), 0.0, M_PI / 2));
  }
  EXPECT_TRUE(conflict_happened(brake, crossed, p));
  EXPECT_FALSE(conflict_happened(brake, stopped, p));
  // It left the simulation before: nothing met the plan.
  EXPECT_FALSE(conflict_happened(brake, std::vector<std::optional<OtherStep>>(kFutureSteps), p));
}

TEST(ClosedLoopMetrics, TheScoreMultipliesItsGatesAndWeighsTheRest) {
  ClosedLoopScore parts;
  EXPECT_DOUBLE_EQ(combine_score(parts).score, 1.0);
  parts.ttc_within_bound = 0.0;
  EXPECT_DOUBLE_EQ(combine_score(parts).score, 11.0 / 16.0);
  parts.driving_direction = 0.5;
  EXPECT_DOUBLE_EQ(combine_score(parts).score, 0.5 * 11.0 / 16.0);
  parts.no_at_fault_collisions = 0.0;
  EXPECT_DOUBLE_EQ(combine_score(parts).score, 0.0);
}
}  // namespace
}  // namespace intentloop
