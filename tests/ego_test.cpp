// The ego's planner and the closed-loop metrics on hand-built fixtures: IDM,
// the jerk-bounded stop, the conflict check, collisions and their fault, TTC,
// comfort, hard brakes, false alarms and the combined score.

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "bridge/process.hpp"

#include "sim/ego/closed_loop_metrics.hpp"
#include "sim/ego/oracle.hpp"
#include "sim/ego/planner.hpp"

namespace intentloop {
namespace {

// A straight road along +x, 300 m, limit 13.89 m/s.
EgoPath straight_path(double limit_mps = 13.89) {
  std::vector<EgoPath::Point> points;
  for (int i = 0; i <= 300; i += 10) points.push_back({{static_cast<double>(i), 0.0}, static_cast<double>(i), limit_mps});
  return EgoPath(points);
}

EgoKinematics ego_at(double x, double speed_mps) {
  EgoKinematics e;
  e.centre_m = {x, 0.0};
  e.speed_mps = speed_mps;
  return e;
}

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

TEST(Oracle, AbsentStepsAreFilledBetweenKnownOnesAndAfterTheLastAtItsVelocity) {
  // Known at steps 1-2 and 5 (x = 1, 2, 5), absent at 3-4 and from step 6 (it left at 1 m per step).
  std::vector<double> xy(2 * kFutureSteps, std::nan(""));
  for (const int k : {1, 2, 5}) {
    xy[2 * (k - 1)] = k;
    xy[2 * (k - 1) + 1] = 0.0;
  }
  const FutureTrack t = filled_track(Eigen::Vector2d::Zero(), xy.data());
  for (int k = 1; k <= kFutureSteps; ++k) EXPECT_NEAR(t[static_cast<std::size_t>(k - 1)].x(), k, 1e-12) << "step " << k;
  // Never in the simulation after now: it stays where it is.
  const std::vector<double> none(2 * kFutureSteps, std::nan(""));
  const FutureTrack standing = filled_track(Eigen::Vector2d(3.0, 4.0), none.data());
  EXPECT_EQ(standing.back(), Eigen::Vector2d(3.0, 4.0));
  // Shifted by 5 ticks: step k is old step k + 5, and past the end it goes on at its last velocity.
  const FutureTrack later = shifted_track(t, 5);
  EXPECT_NEAR(later[0].x(), 6.0, 1e-12);
  EXPECT_NEAR(later.back().x(), 85.0, 1e-12);
}

TEST(Oracle, AFutureHoldsWhileTheEgoKeepsToItsPlanForAFewTicksAndForTheAgentsItSaw) {
  std::vector<PlannedPose> plan;
  for (int k = 1; k <= kFutureSteps; ++k) plan.push_back({Eigen::Vector2d(k * 1.0, 0.0), 0.0, k * 1.0, 10.0});
  ForeseenFutures f;
  const OracleTolerances tol;
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d::Zero(), 10.0, 5.0, tol), 0) << "nothing foreseen yet";
  f.keep(5.0, plan, {"a"}, {Eigen::Vector2d::Zero()}, std::vector<double>(2 * kFutureSteps, 1.0));
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(3.1, 0.0), 10.1, 5.3, tol), 3);  // on plan, 3 ticks on
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(3.5, 0.0), 10.0, 5.3, tol), 0) << "0.5 m off the plan";
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(3.0, 0.0), 9.5, 5.3, tol), 0) << "0.5 m/s slower than planned";
  EXPECT_EQ(f.ticks_it_holds({"a", "b"}, Eigen::Vector2d(3.0, 0.0), 10.0, 5.3, tol), 0) << "b was not foreseen";
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(11.0, 0.0), 10.0, 6.1, tol), 0) << "11 ticks: too old";
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d::Zero(), 10.0, 5.0, tol), 0) << "the same tick";
  EXPECT_THROW(f.keep(6.0, plan, {"a", "b"}, {Eigen::Vector2d::Zero()}, {}), std::invalid_argument);
}

}  // namespace
}  // namespace intentloop
