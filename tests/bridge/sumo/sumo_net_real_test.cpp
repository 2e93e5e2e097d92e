// The converter on the real city nets that ship with SUMO (Berlin, Bologna).

#include <gtest/gtest.h>

#include "bridge/sumo/sumo_net.hpp"
#include "tests/support/net_checks.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

class RealNet : public ::testing::TestWithParam<std::string> {};

TEST_P(RealNet, MatchesIndependentReading) {
  const auto path = test::shipped_net(GetParam());
  ASSERT_TRUE(std::filesystem::exists(path)) << path;
  const SumoNet net = load_sumo_net(path);
  test::expect_matches_independent_reading(net);
  test::expect_well_resampled(net.graph);
}

INSTANTIATE_TEST_SUITE_P(Shipped, RealNet,
                         ::testing::Values("tools/game/DRT/osm.net.xml",
                                           "tools/sumolib/scenario/scenarios/RealWorld/acosta/acosta_buslanes.net.xml",
                                           "tools/sumolib/scenario/scenarios/RealWorld/pasubio/pasubio_buslanes.net.xml"),
                         [](const auto& param_info) {
                           const std::string p = param_info.param;
                           return p.find("DRT") != std::string::npos      ? std::string("berlin")
                                  : p.find("acosta") != std::string::npos ? std::string("bologna_acosta")
                                                                          : std::string("bologna_pasubio");
                         });

TEST(RealNetQueries, BerlinDrivableAreaAndNearestNodes) {
  const SumoNet net = load_sumo_net(test::shipped_net("tools/game/DRT/osm.net.xml"));
  // Every vehicle lane node is drivable for the classes its lane admits, and a
  // point 30 m from every vehicle lane is not. Berlin's bus and delivery lanes
  // (5,846 motor lanes, 3,575 of them for cars) are not a car's.
  std::size_t checked = 0, not_for_cars = 0;
  for (const Lane& lane : net.graph.lanes()) {
    if (!lane.permitted.contains(AgentClass::vehicle)) continue;
    const LaneNode& mid = net.graph.node(lane.first_node + lane.node_count / 2);
    const VClass admitted = lane.vclasses.contains(VClass::passenger) ? VClass::passenger : VClass::bus;
    ASSERT_TRUE(lane.vclasses.contains(admitted)) << lane.id;
    EXPECT_TRUE(net.graph.is_drivable(mid.position, admitted)) << lane.id;
    const auto hit = net.graph.nearest_nodes(mid.position, 1, admitted);
    ASSERT_EQ(hit.size(), 1u);
    EXPECT_LT(hit[0].distance_m, 1e-9);
    if (admitted != VClass::passenger) {
      // The nearest car node lies on another lane.
      const auto car = net.graph.nearest_nodes(mid.position, 1, VClass::passenger);
      ASSERT_EQ(car.size(), 1u);
      EXPECT_NE(net.graph.node(car[0].node).lane, net.graph.node(hit[0].node).lane) << lane.id;
      EXPECT_TRUE(net.graph.lane(net.graph.node(car[0].node).lane).vclasses.contains(VClass::passenger));
      not_for_cars += !net.graph.is_drivable(mid.position, VClass::passenger);
    }
    if (++checked > 3000) break;
  }
  EXPECT_GT(not_for_cars, 10u);
  const auto [lo, hi] = net.graph.bounding_box();
  const Eigen::Vector2d far = lo - Eigen::Vector2d(30, 30);
  EXPECT_FALSE(net.graph.is_drivable(far));
}

}  // namespace
}  // namespace intentloop
