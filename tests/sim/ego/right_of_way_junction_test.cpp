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
// A priority road W-E across a minor road S-N, one car on each, both
// approaching the junction: SUMO's request bits make the minor car yield.
TEST(RightOfWay, OnABuiltPriorityJunctionTheMinorRoadsCarYieldsToTheMajorRoadsAndViceVersa) {
  test::ScratchDir dir("right_of_way");
  const auto scenario = test::plain_road_scenario(
      dir.path(),
      "<nodes><node id=\"W\" x=\"-150\" y=\"0\"/><node id=\"C\" x=\"0\" y=\"0\" type=\"priority\"/><node id=\"E\" x=\"150\" y=\"0\"/>"
      "<node id=\"S\" x=\"0\" y=\"-150\"/><node id=\"N\" x=\"0\" y=\"150\"/></nodes>",
      "<edges><edge id=\"WC\" from=\"W\" to=\"C\" priority=\"3\" numLanes=\"1\" speed=\"13.9\"/>"
      "<edge id=\"CE\" from=\"C\" to=\"E\" priority=\"3\" numLanes=\"1\" speed=\"13.9\"/>"
      "<edge id=\"SC\" from=\"S\" to=\"C\" priority=\"1\" numLanes=\"1\" speed=\"13.9\"/>"
      "<edge id=\"CN\" from=\"C\" to=\"N\" priority=\"1\" numLanes=\"1\" speed=\"13.9\"/></edges>",
      "<routes><vehicle id=\"major\" depart=\"0\"><route edges=\"WC CE\"/></vehicle>"
      "<vehicle id=\"minor\" depart=\"0\"><route edges=\"SC CN\"/></vehicle></routes>",
      60);
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, dir / "cache");
  const SumoNet net = load_sumo_net(c.net_file);
  auto session = open_session(c.sumocfg, {.backend = SumoBackend::libsumo});
  JunctionRules rules(net, *session);
  PlannerParams p;
  bool checked = false;
  for (int step = 0; step < 200 && !checked; ++step) {
    const Frame frame = session->step();
    const AgentState *major = nullptr, *minor = nullptr;
    for (const AgentState& a : frame.agents) {
      if (a.id == "major") major = &a;
      if (a.id == "minor") minor = &a;
    }
    if (!major || !minor || major->lane_id != "WC_0" || minor->lane_id != "SC_0") continue;
    const auto major_link = rules.link_of(*major), minor_link = rules.link_of(*minor);
    ASSERT_TRUE(major_link && minor_link);
    if (major_link->distance_m > 60.0 || minor_link->distance_m > 60.0) continue;
    EXPECT_EQ(major_link->junction, "C");
    EXPECT_EQ(major_link->to_lane, "CE_0");
    EXPECT_EQ(minor_link->to_lane, "CN_0");
    PredictedAgent as_agent;
    as_agent.id = "minor";
    EXPECT_EQ(rules.rate(as_agent, *minor, major_link, p).right_of_way, RightOfWay::agent_yields);
    as_agent.id = "major";
    EXPECT_EQ(rules.rate(as_agent, *major, minor_link, p).right_of_way, RightOfWay::ego_yields);
    checked = true;
  }
  EXPECT_TRUE(checked) << "the two cars never approached the junction together";
}
}  // namespace
}  // namespace intentloop
