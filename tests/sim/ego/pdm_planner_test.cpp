// The proposal planner (sim/ego/pdm_planner.hpp): the risk budget, the right
// of way's weight on violation modes, the emergency brake; and the right of
// way itself read from SUMO on a built priority junction.

#include <gtest/gtest.h>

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

// A cyclist (1.8 m x 0.65 m) riding along +x at 4 m/s, 15 m ahead, `beside_m` to the ego's left.
RatedAgent cyclist_ahead(double beside_m) {
  PredictedAgent a;
  a.id = "bike";
  a.length_m = 1.8;
  a.width_m = 0.65;
  Trajectory t;
  for (int k = 0; k < kFutureSteps; ++k) t.xy[static_cast<std::size_t>(k)] = {15.0 + 0.4 * (k + 1), beside_m};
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
}  // namespace
}  // namespace intentloop
