// Our own collision and off-road checks, on a net generated in the test.

#include <gtest/gtest.h>

#include "bridge/sumo/sumo_net.hpp"
#include "sim/record/safety_checks.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

AgentState car(const std::string& id, Eigen::Vector2d centre, double heading = 0.0) {
  AgentState a;
  a.id = id;
  a.centre_m = centre;
  a.heading_rad = heading;
  a.length_m = 4.5;
  a.width_m = 1.8;
  return a;
}

class Safety : public ::testing::Test {
 protected:
  void SetUp() override {
    test::write_text(dir.path(), "n.nod.xml", R"(<nodes><node id="a" x="0" y="0"/><node id="b" x="300" y="0"/></nodes>)");
    test::write_text(dir.path(), "e.edg.xml", R"(<edges><edge id="ab" from="a" to="b" numLanes="2" speed="13.89"/></edges>)");
    net = std::make_unique<SumoNet>(load_sumo_net(test::netconvert(
        dir.path(), "road", {"--node-files", (dir / "n.nod.xml").string(), "--edge-files", (dir / "e.edg.xml").string()})));
    lane0 = net->graph.node(net->graph.node_at(*net->graph.find_lane("ab_0"), 100.0)).position;
    lane1 = net->graph.node(net->graph.node_at(*net->graph.find_lane("ab_1"), 100.0)).position;
  }
  test::ScratchDir dir{"safety"};
  std::unique_ptr<SumoNet> net;
  Eigen::Vector2d lane0, lane1;
};

TEST_F(Safety, BoxesDrivenIntoEachOtherCollideNeighboursOnAdjacentLanesDoNot) {
  Frame f;
  f.time_s = 12.3;
  // Side by side on the two lanes (3.2 m apart): no collision.
  f.agents = {car("a", lane0), car("b", lane1)};
  EXPECT_TRUE(check_safety(f, net->graph).empty());
  // b drives towards a: 4.6 m behind it is clear, 4.4 m overlaps.
  f.agents = {car("a", lane0), car("b", lane0 + Eigen::Vector2d(4.6, 0))};
  EXPECT_TRUE(check_safety(f, net->graph).empty());
  f.agents = {car("a", lane0), car("b", lane0 + Eigen::Vector2d(4.4, 0))};
  auto events = check_safety(f, net->graph);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].type, SafetyEventType::collision);
  EXPECT_EQ(events[0].agent, "a");
  EXPECT_EQ(events[0].other, "b");
  EXPECT_DOUBLE_EQ(events[0].time_s, 12.3);
  // A wrong-way car nose to nose, crossing from the other lane at an angle.
  f.agents = {car("a", lane0), car("z", lane0 + Eigen::Vector2d(2.0, 1.2), 2.6)};
  EXPECT_EQ(check_safety(f, net->graph).size(), 1u);
  // Long vehicles far apart in centre terms still collide when their ends overlap.
  AgentState truck = car("t", lane0 + Eigen::Vector2d(16.0, 0));
  truck.length_m = 18.0;
  AgentState bus = car("u", lane0);
  bus.length_m = 15.0;
  f.agents = {truck, bus};
  EXPECT_EQ(check_safety(f, net->graph).size(), 1u);
}

TEST_F(Safety, OffRoadIsAVehicleCentreOutsideEveryVehicleLane) {
  Frame f;
  f.agents = {car("on", lane0 + Eigen::Vector2d(0, -1.5)), car("off", lane0 + Eigen::Vector2d(0, -6.0))};
  AgentState walker = car("ped", lane0 + Eigen::Vector2d(0, -8.0));
  walker.agent_class = AgentClass::pedestrian;
  walker.length_m = walker.width_m = 0.5;
  f.agents.push_back(walker);
  const auto events = check_safety(f, net->graph);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].type, SafetyEventType::offroad);
  EXPECT_EQ(events[0].agent, "off");
}

TEST_F(Safety, PedestriansSharingASidewalkAreNotCollisions) {
  Frame f;
  AgentState p = car("p1", lane0), q = car("p2", lane0 + Eigen::Vector2d(0.2, 0));
  p.agent_class = q.agent_class = AgentClass::pedestrian;
  p.length_m = p.width_m = q.length_m = q.width_m = 0.5;
  f.agents = {p, q};
  EXPECT_TRUE(check_safety(f, net->graph).empty());
  EXPECT_EQ(check_safety(f, net->graph, {.pedestrian_pairs = true}).size(), 1u);
}

TEST(SafetyPermissions, ACarOnABusOnlyLaneIsOffItsDrivableAreaABusIsNot) {
  test::ScratchDir dir{"safety-bus"};
  test::write_text(dir.path(), "n.nod.xml", R"(<nodes><node id="a" x="0" y="0"/><node id="b" x="300" y="0"/></nodes>)");
  test::write_text(dir.path(), "e.edg.xml", R"(<edges><edge id="ab" from="a" to="b" numLanes="2" speed="13.89">
    <lane index="0" allow="bus"/></edge></edges>)");
  const SumoNet net = load_sumo_net(test::netconvert(
      dir.path(), "road", {"--node-files", (dir / "n.nod.xml").string(), "--edge-files", (dir / "e.edg.xml").string()}));
  const Eigen::Vector2d bus_lane = net.graph.node(net.graph.node_at(*net.graph.find_lane("ab_0"), 100.0)).position;
  const Eigen::Vector2d car_lane = net.graph.node(net.graph.node_at(*net.graph.find_lane("ab_1"), 100.0)).position;
  Frame f;
  AgentState intruder = car("car", bus_lane), bus = car("bus", bus_lane + Eigen::Vector2d(30, 0));
  intruder.vclass = "passenger";
  bus.vclass = "bus";
  AgentState legal = car("other", car_lane);
  legal.vclass = "passenger";
  f.agents = {bus, intruder, legal};
  const auto events = check_safety(f, net.graph);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].type, SafetyEventType::offroad);
  EXPECT_EQ(events[0].agent, "car");
}

}  // namespace
}  // namespace intentloop
