// Front bumper -> centre, checked against SUMO's own geometry: the test asks
// libsumo directly (the session runs embedded, in this process) where the
// vehicle's front is and how far along its lane it is.

#include <gtest/gtest.h>

#include <libsumo/libsumo.h>

#include <cmath>

#include "bridge/sumo/sumo_session.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

TEST(Bumper, CentreIsHalfALengthBehindTheFrontAlongTheLane) {
  test::ScratchDir dir("bumper");
  const auto scenario = test::plain_road_scenario(dir.path(), R"(<nodes><node id="a" x="0" y="0"/><node id="b" x="400" y="0"/></nodes>)",
                                                  R"(<edges><edge id="ab" from="a" to="b" numLanes="1" speed="13.89"/></edges>)",
                                                  R"(<routes>
  <vType id="long" length="12.0" width="2.5" sigma="0"/>
  <vehicle id="truck" type="long" depart="0"><route edges="ab"/></vehicle>
</routes>)",
                                                  20);
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, dir / "cache");
  auto session = open_session(c.sumocfg, {.backend = SumoBackend::libsumo});
  int checked = 0;
  for (int i = 0; i < 100; ++i) {
    const Frame f = session->step();
    if (f.agents.empty()) continue;
    const AgentState& a = f.agents.front();
    ASSERT_EQ(a.id, "truck");
    EXPECT_DOUBLE_EQ(a.length_m, 12.0);
    EXPECT_DOUBLE_EQ(a.width_m, 2.5);
    const libsumo::TraCIPosition front = libsumo::Vehicle::getPosition("truck");
    const double lane_pos = libsumo::Vehicle::getLanePosition("truck");
    const auto lane_shape = libsumo::Lane::getShape("ab_0").value;
    // The lane runs along +x: the centre is at lane start + lane position - length / 2.
    EXPECT_NEAR(a.centre_m.x(), lane_shape.front().x + lane_pos - 6.0, 1e-6);
    EXPECT_NEAR(a.centre_m.y(), lane_shape.front().y, 1e-6);
    EXPECT_NEAR(a.centre_m.x(), front.x - 6.0, 1e-9);
    EXPECT_NEAR(a.heading_rad, 0.0, 1e-9);  // SUMO angle 90 (east) -> 0 rad
    EXPECT_NEAR(a.velocity_mps.x(), a.speed_mps, 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 50);
}

}  // namespace
}  // namespace intentloop
