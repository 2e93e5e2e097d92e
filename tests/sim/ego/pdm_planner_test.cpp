// The proposal planner (sim/ego/pdm_planner.hpp): the risk budget, the right
// of way's weight on violation modes, the emergency brake; and the right of
// way itself read from SUMO on a built priority junction.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/ego/pdm_planner.hpp"
#include "sim/ego/right_of_way.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {
EgoPath straight_path() {
  std::vector<EgoPath::Point> points;
  for (int i = 0; i <= 40; ++i) points.push_back({Eigen::Vector2d(5.0 * i, 0.0), 5.0 * i, 13.9});
  return EgoPath(points);
}

Trajectory standing_at(const Eigen::Vector2d& xy, double p) {
  Trajectory t;
  t.xy.fill(xy);
  t.score = p;
  return t;
}

// A car standing across the ego's lane `ahead_m` on with probability p; its other mode far off the road.
RatedAgent across_the_lane(double ahead_m, double p, RightOfWay row, bool committed) {
  PredictedAgent a;
  a.id = "crosser";
  a.heading_rad = std::numbers::pi / 2.0;
  a.prediction.modes = {standing_at({ahead_m, 0.0}, p), standing_at({ahead_m, 60.0}, 1.0 - p)};
  return {a, row, committed};
}

// A car waiting 10 m beside the ego's lane, `ahead_m` on; its one mode drives into the lane within 2 s and stops there.
RatedAgent entering_the_lane(double ahead_m, RightOfWay row, bool committed) {
  PredictedAgent a;
  a.id = "crosser";
  a.heading_rad = std::numbers::pi / 2.0;
  Trajectory t;
  for (int k = 0; k < kFutureSteps; ++k) t.xy[static_cast<std::size_t>(k)] = {ahead_m, -10.0 + 10.0 * std::min(1.0, (k + 1) / 20.0)};
  t.score = 1.0;
  a.prediction.modes = {t};
  return {a, row, committed};
}

const EgoKinematics kMoving{{Eigen::Vector2d::Zero(), 0.0, 10.0, 4.5, 1.8}, 0.0};

TEST(PdmPlanner, ModesWithinTheRiskBudgetAreIgnoredAndOneAboveItIsNot) {
  PlannerParams p;
  ASSERT_DOUBLE_EQ(p.risk_budget, 0.1);
  const PdmDecision within = pdm_tick(straight_path(), kMoving, std::nullopt, {across_the_lane(35.0, 0.08, RightOfWay::unrelated, false)}, p);
  EXPECT_EQ(within.chosen, within.proposals.size() - 1) << within.proposals[within.chosen].name;
  EXPECT_FALSE(within.command.braking_for_conflict);
  EXPECT_NEAR(within.proposals.back().risk, 0.08, 1e-12);

  const PdmDecision above = pdm_tick(straight_path(), kMoving, std::nullopt, {across_the_lane(35.0, 0.15, RightOfWay::unrelated, false)}, p);
  EXPECT_LT(above.chosen, above.proposals.size() - 1);
  EXPECT_LE(above.proposals[above.chosen].risk, p.risk_budget);
  EXPECT_TRUE(above.command.braking_for_conflict);
  ASSERT_TRUE(above.command.conflict);
  EXPECT_EQ(above.command.conflict->agent, "crosser");
  EXPECT_LT(above.command.accel_mps2, within.command.accel_mps2);
  // Two agents each within the budget, together above it: the risk is expected over all of them.
  RatedAgent second = across_the_lane(36.0, 0.08, RightOfWay::unrelated, false);
  second.agent.id = "second";
  const PdmDecision both = pdm_tick(straight_path(), kMoving, std::nullopt, {across_the_lane(35.0, 0.08, RightOfWay::unrelated, false), second}, p);
  EXPECT_LT(both.chosen, both.proposals.size() - 1);
}

TEST(PdmPlanner, AModeOfAnAgentThatMustYieldDoesNotStopTheEgoUnlessTheAgentIsCommitted) {
  PlannerParams p;
  const PdmDecision yields = pdm_tick(straight_path(), kMoving, std::nullopt, {entering_the_lane(35.0, RightOfWay::agent_yields, false)}, p);
  EXPECT_EQ(yields.chosen, yields.proposals.size() - 1);
  EXPECT_FALSE(yields.command.braking_for_conflict);
  EXPECT_NEAR(yields.proposals.back().risk, p.yielding_mode_weight, 1e-12);

  for (const auto& [row, committed] : {std::pair{RightOfWay::ego_yields, false}, std::pair{RightOfWay::unrelated, false},
                                       std::pair{RightOfWay::agent_yields, true}}) {
    const PdmDecision d = pdm_tick(straight_path(), kMoving, std::nullopt, {entering_the_lane(35.0, row, committed)}, p);
    EXPECT_TRUE(d.command.braking_for_conflict) << to_string(row) << " committed " << committed;
    EXPECT_LT(d.chosen, d.proposals.size() - 1) << to_string(row);
    EXPECT_EQ(d.proposals[d.chosen].risk, 0.0) << to_string(row) << ": the slower proposal it takes stays clear";
    EXPECT_FALSE(d.emergency_brake);
  }
}

TEST(PdmPlanner, AYieldingAgentThatAlreadyStandsInTheWayCountsInFull) {
  PlannerParams p;
  // Its modes all stand where it is, across the ego's lane 35 m on: it is there, whatever the right of way says.
  RatedAgent stuck = across_the_lane(35.0, 1.0, RightOfWay::agent_yields, false);
  stuck.agent.prediction.modes = {standing_at({35.0, 0.0}, 1.0)};
  const PdmDecision d = pdm_tick(straight_path(), kMoving, std::nullopt, {stuck}, p);
  EXPECT_TRUE(d.command.braking_for_conflict);
  EXPECT_LT(d.chosen, d.proposals.size() - 1);
}

TEST(PdmPlanner, AModeMetWithinTwoSecondsOnEveryProposalBrakesAsHardAsTheJerkAllows) {
  PlannerParams p;
  const PdmDecision d = pdm_tick(straight_path(), kMoving, std::nullopt, {across_the_lane(12.0, 1.0, RightOfWay::unrelated, false)}, p);
  EXPECT_TRUE(d.emergency_brake);
  EXPECT_NEAR(d.command.accel_mps2, -p.max_jerk_mps3 * kStepLength_s, 1e-12);
  // Far enough ahead to stop comfortably: no emergency.
  const PdmDecision far = pdm_tick(straight_path(), kMoving, std::nullopt, {across_the_lane(45.0, 1.0, RightOfWay::unrelated, false)}, p);
  EXPECT_FALSE(far.emergency_brake);
}

TEST(PdmPlanner, AStandingEgoHitByAModeIsNotAtFaultAndAFreeRoadGoesAtFullSpeed) {
  PlannerParams p;
  const EgoKinematics standing{{Eigen::Vector2d::Zero(), 0.0, 0.0, 4.5, 1.8}, 0.0};
  const PdmDecision free_road = pdm_tick(straight_path(), standing, std::nullopt, {}, p);
  EXPECT_EQ(free_road.chosen, free_road.proposals.size() - 1);
  EXPECT_GT(free_road.command.accel_mps2, 0.0);
  // The stop proposal stands: a mode on the ego's own spot is no risk of its.
  const PdmDecision on_it = pdm_tick(straight_path(), standing, std::nullopt, {across_the_lane(0.5, 1.0, RightOfWay::unrelated, false)}, p);
  EXPECT_EQ(on_it.proposals.front().risk, 0.0);
  EXPECT_EQ(on_it.proposals[on_it.chosen].name, "stop");
}

// A cyclist (1.8 m x 0.65 m) riding along +x at 4 m/s, `ahead_m` ahead, `beside_m` to the ego's left.
RatedAgent cyclist_ahead(double beside_m, double ahead_m = 15.0) {
  PredictedAgent a;
  a.id = "bike";
  a.length_m = 1.8;
  a.width_m = 0.65;
  Trajectory t;
  for (int k = 0; k < kFutureSteps; ++k) t.xy[static_cast<std::size_t>(k)] = {ahead_m + 0.4 * (k + 1), beside_m};
  t.score = 1.0;
  a.prediction.modes = {t};
  return {a, RightOfWay::unrelated, false};
}

TEST(PdmPlanner, ACyclistInTheBikeLaneBesideIsPassedAndOneInTheEgosLaneIsNot) {
  PlannerParams p;
  // netgenerate's bike lane (1 m) beside a 3.2 m car lane: centres 2.1 m apart. With
  // conflict_margin (0.5 m) at the sides too the boxes would meet, and the ego crawled behind.
  const PdmDecision beside = pdm_tick(straight_path(), kMoving, std::nullopt, {cyclist_ahead(2.1)}, p);
  EXPECT_EQ(beside.chosen, beside.proposals.size() - 1) << beside.proposals[beside.chosen].name;
  EXPECT_FALSE(beside.command.braking_for_conflict);
  p.lateral_margin_m = p.conflict_margin_m;
  const PdmDecision wide = pdm_tick(straight_path(), kMoving, std::nullopt, {cyclist_ahead(2.1)}, p);
  EXPECT_LT(wide.chosen, wide.proposals.size() - 1);
  // In the ego's own lane it is followed, margins or not.
  const PdmDecision ahead = pdm_tick(straight_path(), kMoving, std::nullopt, {cyclist_ahead(0.3)}, PlannerParams{});
  EXPECT_LT(ahead.chosen, ahead.proposals.size() - 1);
}

// A straight road along +x: the ego's 3.2 m lane and, when `left_lane`, a
// 3.2 m car lane of its direction on the left for `left_lane_m` of it.
EgoPath road(bool left_lane, double left_lane_m = 1e9) {
  std::vector<EgoPath::Point> points;
  for (int i = 0; i <= 40; ++i) {
    const double s = 5.0 * i;
    points.push_back({Eigen::Vector2d(s, 0.0), s, 13.9, left_lane && s < left_lane_m ? 1.6 + 3.2 : 1.6, 1.6});
  }
  return EgoPath(points);
}

// A cyclist in the right half of the ego's lane, 25 m ahead at 4 m/s: met
// within the horizon, after the 30 m an offset takes at 10 m/s.
RatedAgent cyclist_in_lane() { return cyclist_ahead(-0.9, 25.0); }

bool offers_left_offset(const PdmDecision& d) {
  return std::any_of(d.proposals.begin(), d.proposals.end(), [](const Proposal& q) { return q.lateral_offset_m > 0.0; });
}

TEST(PdmPlanner, ACyclistInTheEgosLaneIsPassedAtAnOffsetWhereTheLaneBesideIsFree) {
  PlannerParams p;
  const PdmDecision passes = pdm_tick(road(true), kMoving, std::nullopt, {cyclist_in_lane()}, p);
  const Proposal& chosen = passes.proposals[passes.chosen];
  EXPECT_EQ(chosen.lateral_offset_m, 1.0) << chosen.name;
  EXPECT_EQ(chosen.name, "idm 1 left 1");
  EXPECT_FALSE(passes.command.braking_for_conflict);
  EXPECT_FALSE(passes.emergency_brake);
  EXPECT_GT(passes.proposals.back().risk, p.risk_budget) << "on the centreline it would meet the cyclist";
  // From rest the offset is reached along a smoothstep over the ramp: no sideways step, then held.
  const double ramp_m = std::max(p.lateral_ramp_min_m, kMoving.speed_mps * p.lateral_ramp_s);
  double before = 0.0;
  for (const PlannedPose& e : chosen.poses) {
    const double u = std::min(1.0, e.s_m / ramp_m), expected = 3 * u * u - 2 * u * u * u;
    EXPECT_NEAR(e.lateral_offset_m, expected, 1e-12);
    EXPECT_NEAR(e.centre_m.y(), expected, 1e-9);
    EXPECT_GE(e.lateral_offset_m, before);
    before = e.lateral_offset_m;
  }
  EXPECT_EQ(chosen.poses.back().lateral_offset_m, 1.0);
  // Without the lane beside the box would leave the ego's lane: no offset is offered, and it brakes.
  const PdmDecision narrow = pdm_tick(road(false), kMoving, std::nullopt, {cyclist_in_lane()}, p);
  EXPECT_FALSE(offers_left_offset(narrow));
  EXPECT_TRUE(narrow.command.braking_for_conflict);
  // Nor where the lane beside ends before the proposal horizon (40 m at 10 m/s)
  // and a move back (30 m) would be done.
  EXPECT_FALSE(offers_left_offset(pdm_tick(road(true, 60.0), kMoving, std::nullopt, {cyclist_in_lane()}, p)));
  EXPECT_TRUE(offers_left_offset(pdm_tick(road(true, 80.0), kMoving, std::nullopt, {cyclist_in_lane()}, p)));
  // A move must gain lateral_switch_gain over keeping the course: with all of the score, none does.
  PlannerParams sticky = p;
  sticky.lateral_switch_gain = 1.0;
  const PdmDecision kept = pdm_tick(road(true), kMoving, std::nullopt, {cyclist_in_lane()}, sticky);
  EXPECT_EQ(kept.proposals[kept.chosen].lateral_offset_m, 0.0);
  EXPECT_TRUE(kept.command.braking_for_conflict);
  // ... but a move under way is kept: the ego already moving left goes on.
  EgoKinematics moving_left = kMoving;
  moving_left.lateral = chosen.lateral_after_step;
  const PdmDecision goes_on = pdm_tick(road(true), moving_left, std::nullopt, {cyclist_in_lane()}, sticky);
  EXPECT_EQ(goes_on.proposals[goes_on.chosen].lateral_offset_m, 1.0) << goes_on.proposals[goes_on.chosen].name;
  // Nor with the offsets turned off.
  p.lateral_offsets_m.clear();
  EXPECT_TRUE(pdm_tick(road(true), kMoving, std::nullopt, {cyclist_in_lane()}, p).command.braking_for_conflict);
}

TEST(PdmPlanner, AnOffsetIsNotTakenIntoACarBesideTheEgoEvenOneBehindItsCentre) {
  // A car in the lane beside, its centre 1 m behind the ego's and 0.3 m right
  // of its lane's centre, a little faster than the ego: moving over 1 m would
  // hit it side on.
  PredictedAgent car;
  car.id = "beside";
  Trajectory t;
  for (int k = 0; k < kFutureSteps; ++k) t.xy[static_cast<std::size_t>(k)] = {-1.0 + 1.15 * (k + 1), 2.9};
  t.score = 1.0;
  car.prediction.modes = {t};
  const PdmDecision d = pdm_tick(road(true), kMoving, std::nullopt, {cyclist_in_lane(), {car, RightOfWay::unrelated, false}}, PlannerParams{});
  EXPECT_EQ(d.proposals[d.chosen].lateral_offset_m, 0.0) << d.proposals[d.chosen].name;
  EXPECT_TRUE(d.command.braking_for_conflict);
  // At full speed the ego draws level with it as it moves over (the car's
  // centre 0.4-1.9 m behind the ego's): a meeting the ego is at fault for.
  const auto full_left = std::find_if(d.proposals.begin(), d.proposals.end(), [](const Proposal& q) { return q.name == "idm 1 left 1"; });
  ASSERT_NE(full_left, d.proposals.end());
  EXPECT_GE(full_left->risk, 1.0);
}

TEST(PdmPlanner, AnEgoHeldAtAnOffsetReturnsToTheCentrelineWhenTheWayIsClear) {
  PlannerParams p;
  EgoKinematics held = kMoving;
  held.lateral = {.offset_m = 1.0, .slope = 0.0, .target_m = 1.0, .remaining_m = 0.0};
  held.centre_m = {0.0, 1.0};
  const PdmDecision d = pdm_tick(road(true), held, std::nullopt, {}, p);
  const Proposal& chosen = d.proposals[d.chosen];
  EXPECT_EQ(chosen.lateral_offset_m, 0.0) << chosen.name;
  EXPECT_EQ(d.chosen, d.proposals.size() - 1);
  EXPECT_TRUE(chosen.moves_sideways);
  EXPECT_GT(chosen.poses.front().lateral_offset_m, 0.99);
  EXPECT_LT(chosen.poses.front().lateral_offset_m, 1.0);
  EXPECT_EQ(chosen.poses.back().lateral_offset_m, 0.0);
  EXPECT_FALSE(chosen.lateral_after_step.on_centreline());
  // Back to the centre is always offered, also where no offset would fit (into a junction).
  const PdmDecision narrow = pdm_tick(road(false), held, std::nullopt, {}, p);
  EXPECT_EQ(narrow.proposals[narrow.chosen].lateral_offset_m, 0.0);
  EXPECT_FALSE(offers_left_offset(narrow));
}

TEST(PdmPlanner, AMoveUnderWayGoesOnAsPlannedFromTickToTick) {
  PlannerParams p;
  p.lateral_offsets_m = {1.0};
  const auto left = [](const std::vector<Proposal>& all) {
    return *std::find_if(all.begin(), all.end(), [](const Proposal& q) { return q.name == "idm 1 left 1"; });
  };
  EgoKinematics ego = kMoving;
  const EgoPath base = road(true);
  const Proposal first = left(make_proposals(base, ego, std::nullopt, p));
  // Each tick the ego takes the first step and plans again from where it is.
  std::vector<Proposal> ticks{first};
  double travelled_m = 0.0;
  for (int tick = 1; tick < 30; ++tick) {
    const Proposal& last = ticks.back();
    travelled_m += last.poses.front().s_m;
    ego.speed_mps = last.poses.front().speed_mps;
    ego.accel_mps2 = last.accel_mps2.front();
    ego.lateral = last.lateral_after_step;
    std::vector<EgoPath::Point> points;  // the road from the ego's new place on
    for (const EgoPath::Point& q : base.points()) points.push_back({q.xy - Eigen::Vector2d(travelled_m, 0.0), q.s_m - travelled_m, q.speed_limit_mps, q.left_room_m, q.right_room_m});
    ticks.push_back(left(make_proposals(EgoPath(points), ego, std::nullopt, p)));
    // Its offsets are the first plan's, one step on per tick.
    EXPECT_NEAR(ticks.back().poses.front().lateral_offset_m, first.poses[static_cast<std::size_t>(tick)].lateral_offset_m, 1e-9) << "tick " << tick;
  }
  EXPECT_GT(ticks.back().poses.front().lateral_offset_m, 0.9) << "29 ticks at 10 m/s: the 30 m move is nearly done";
}
}  // namespace
}  // namespace intentloop
