// The converter on the real city nets that ship with SUMO (Berlin, Bologna).

#include <gtest/gtest.h>

#include "bridge/sumo_net.hpp"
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
  // Every vehicle lane node is drivable, and a point 30 m from every vehicle lane is not.
  std::size_t checked = 0;
  for (const Lane& lane : net.graph.lanes()) {
    if (!lane.permitted.contains(AgentClass::vehicle)) continue;
    const LaneNode& mid = net.graph.node(lane.first_node + lane.node_count / 2);
    EXPECT_TRUE(net.graph.is_drivable(mid.position)) << lane.id;
    const auto hit = net.graph.nearest_nodes(mid.position, 1, AgentClass::vehicle);
    ASSERT_EQ(hit.size(), 1u);
    EXPECT_LT(hit[0].distance_m, 1e-9);
    if (++checked > 500) break;
  }
  const auto [lo, hi] = net.graph.bounding_box();
  const Eigen::Vector2d far = lo - Eigen::Vector2d(30, 30);
  EXPECT_FALSE(net.graph.is_drivable(far));
}

}  // namespace
}  // namespace intentloop
