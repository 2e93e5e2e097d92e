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

struct Drive {
  double max_sideways_m = 0.0;         ///< Centre step sideways of the heading at its start.
  double max_lateral_accel_mps2 = 0.0; ///< Of the centre's path, by central differences over +-0.2 s, above 2 m/s.
  double max_speed_at_kink_mps = 0.0;  ///< While the front is within 2 m of the kink.
  double speed_after_mps = 0.0;        ///< 150 m past the kink.
  std::size_t commands = 0;
  std::size_t lanes_with_corners = 0;
  std::size_t lanes_with_corners_when_off = 0;  ///< corner_lateral_accel: 0
};

// A car along ab (straight, 200 m) then bc, which turns 60 degrees left 15 m
// after the junction: too close to brake for on bc alone. The kink is kept as
// drawn (fillet_corners: false), as OpenStreetMap nets had them.
Drive drive_through_kink(bool governed) {
  test::ScratchDir dir(governed ? "corner-speed-governed" : "corner-speed-free");
  const Eigen::Vector2d kink(215.0, 0.0), end = kink + 300.0 * Eigen::Vector2d(std::cos(kPi / 3), std::sin(kPi / 3));
  const std::string end_xy = std::to_string(end.x()) + "," + std::to_string(end.y());
  const auto scenario = test::plain_road_scenario(
      dir.path(),
      "<nodes><node id=\"a\" x=\"0\" y=\"0\"/><node id=\"b\" x=\"200\" y=\"0\"/><node id=\"c\" x=\"" + std::to_string(end.x()) +
          "\" y=\"" + std::to_string(end.y()) + "\"/></nodes>",
      "<edges><edge id=\"ab\" from=\"a\" to=\"b\" numLanes=\"1\" speed=\"13.89\"/>"
      "<edge id=\"bc\" from=\"b\" to=\"c\" numLanes=\"1\" speed=\"13.89\" shape=\"200,0 215,0 " + end_xy + "\"/></edges>",
      R"(<routes>
  <vType id="exact" sigma="0" speedFactor="1" speedDev="0"/>
  <vehicle id="car" type="exact" depart="0" departSpeed="max"><route edges="ab bc"/></vehicle>
</routes>)",
      60, ", fillet_corners: false");
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, dir / "cache");
  const SumoNet net = load_sumo_net(c.net_file);
  CornerSpeedGovernor governor(net.graph);
  auto session = open_session(c.sumocfg, {.backend = SumoBackend::libsumo});
  Drive out;
  out.lanes_with_corners_when_off = CornerSpeedGovernor(net.graph, {.max_lateral_accel_mps2 = 0.0}).lanes_with_corners();
  std::optional<AgentState> last;
  std::vector<Eigen::Vector2d> centres;
  for (int i = 0; i < 600; ++i) {
    const Frame f = session->step();
    if (f.agents.empty()) {
      if (last) break;  // arrived
      continue;
    }
    const AgentState& a = f.agents.front();
    if (governed) governor.act(f, *session);
    if (last) {
      const Eigen::Vector2d step = a.centre_m - last->centre_m;
      const Eigen::Vector2d left(-std::sin(last->heading_rad), std::cos(last->heading_rad));
      out.max_sideways_m = std::max(out.max_sideways_m, std::abs(left.dot(step)));
    }
    centres.push_back(a.centre_m);
    if (centres.size() >= 5) {
      const auto n = centres.size();
      const Eigen::Vector2d v = (centres[n - 1] - centres[n - 5]) / 0.4, acc = (centres[n - 1] - 2 * centres[n - 3] + centres[n - 5]) / 0.04;
      if (v.norm() > 2.0) out.max_lateral_accel_mps2 = std::max(out.max_lateral_accel_mps2, std::abs(v.x() * acc.y() - v.y() * acc.x()) / v.norm());
    }
    const Eigen::Vector2d front = a.centre_m + 0.5 * a.length_m * Eigen::Vector2d(std::cos(a.heading_rad), std::sin(a.heading_rad));
    if ((front - kink).norm() < 2.0) out.max_speed_at_kink_mps = std::max(out.max_speed_at_kink_mps, a.speed_mps);
    if ((front - kink).norm() < 150.0 + 1.0 && (front - kink).norm() > 150.0 - 1.0 && front.y() > 1.0) out.speed_after_mps = a.speed_mps;
    last = a;
  }
  out.commands = governor.commands();
  out.lanes_with_corners = governor.lanes_with_corners();
  return out;
}

TEST(CornerSpeed, SumoTakesAKinkAtFullSpeedUnlessGovernedThenBrakesBeforeTheJunctionAndResumes) {
  const Drive free = drive_through_kink(false);
  // The defect: at the limit, the kink bends the car's path far beyond a car's
  // grip (the reported body rounds it over half a length, bridge/sumo/body_follower.hpp).
  EXPECT_GT(free.max_speed_at_kink_mps, 13.0);
  EXPECT_GT(free.max_lateral_accel_mps2, 20.0);

  const Drive governed = drive_through_kink(true);
  const CornerSpeedOptions options;
  const double kink_speed_mps = std::sqrt(options.max_lateral_accel_mps2 * options.body_length_m / (kPi / 3));
  EXPECT_EQ(governed.lanes_with_corners, 1u);
  EXPECT_EQ(governed.lanes_with_corners_when_off, 0u);
  EXPECT_GT(governed.commands, 0u);
  // Within 2 m of the kink: at most the speed it brakes from there to the kink's
  // (the front is found from the reported pose, a few centimetres off SUMO's).
  EXPECT_LE(governed.max_speed_at_kink_mps, std::sqrt(kink_speed_mps * kink_speed_mps + 2.0 * options.braking_mps2 * 2.0) + 0.3);
  EXPECT_GT(governed.max_speed_at_kink_mps, 0.5 * kink_speed_mps);
  EXPECT_LT(governed.max_sideways_m, 1.0);
  EXPECT_LT(governed.max_lateral_accel_mps2, 8.0);
  // Its own top speed is back once the kink is behind it.
  EXPECT_GT(governed.speed_after_mps, 13.0);
}

TEST(CornerSpeed, AStraightRoadCostsNoCommand) {
  test::ScratchDir dir("corner-speed-straight");
  const auto scenario = test::plain_road_scenario(dir.path(), R"(<nodes><node id="a" x="0" y="0"/><node id="b" x="400" y="0"/></nodes>)",
                                                  R"(<edges><edge id="ab" from="a" to="b" numLanes="2" speed="13.89"/></edges>)",
                                                  R"(<routes>
  <vehicle id="car" depart="0"><route edges="ab"/></vehicle>
</routes>)",
                                                  40);
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, dir / "cache");
  const SumoNet net = load_sumo_net(c.net_file);
  CornerSpeedGovernor governor(net.graph);
  auto session = open_session(c.sumocfg, {.backend = SumoBackend::libsumo});
  int seen = 0;
  for (int i = 0; i < 300; ++i) {
    const Frame f = session->step();
    seen += static_cast<int>(f.agents.size());
    governor.act(f, *session);
  }
  EXPECT_GT(seen, 100);
  EXPECT_EQ(governor.lanes_with_corners(), 0u);
  EXPECT_EQ(governor.commands(), 0u);
}
}  // namespace
}  // namespace intentloop
