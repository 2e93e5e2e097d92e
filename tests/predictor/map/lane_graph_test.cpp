// LaneGraph on hand-made lanes with known geometry.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "predictor/map/lane_graph.hpp"

namespace intentloop {
namespace {

LaneSpec straight_lane(std::string id, std::string edge, int index, Eigen::Vector2d a, Eigen::Vector2d b,
                       ClassSet classes = ClassSet::of(AgentClass::vehicle)) {
  LaneSpec s;
  s.id = std::move(id);
  s.edge_id = std::move(edge);
  s.index = index;
  s.shape = {a, b};
  s.length_m = (b - a).norm();
  s.width_m = 3.2;
  s.speed_limit_mps = 13.89;
  s.permitted = classes;
  return s;
}

// Two parallel eastbound lanes (y = 0 and y = 3.2) and one westbound opposite lane.
LaneGraph two_lane_road(ClassSet change_left = ClassSet::all()) {
  std::vector<LaneSpec> specs = {straight_lane("E_0", "E", 0, {0, 0}, {100, 0}),
                                 straight_lane("E_1", "E", 1, {0, 3.2}, {100, 3.2}),
                                 straight_lane("W_0", "W", 0, {100, 6.4}, {0, 6.4})};
  specs[0].change_left = change_left;
  return LaneGraph::build(std::move(specs), {}, {{1, 2}, {2, 1}}, "road");
}

TEST(LaneGraph, ResamplesWithinSpacingKeepingEnds) {
  LaneSpec bent = straight_lane("L", "L", 0, {0, 0}, {10, 0});
  bent.shape = {{0, 0}, {10.5, 0}, {10.5, 7.3}};
  const LaneGraph g = LaneGraph::build({bent}, {}, {}, "bent", {.max_node_spacing_m = 1.0});
  const Lane& lane = g.lane(0);
  ASSERT_GE(lane.node_count, 19u);
  EXPECT_TRUE(g.node(lane.first_node).position.isApprox(Eigen::Vector2d(0, 0)));
  EXPECT_TRUE(g.node(lane.last_node()).position.isApprox(Eigen::Vector2d(10.5, 7.3)));
  for (NodeId n = lane.first_node; n < lane.last_node(); ++n) {
    EXPECT_LE((g.node(n + 1).position - g.node(n).position).norm(), 1.0 + 1e-9);
    EXPECT_GT(g.node(n + 1).arc_length_m, g.node(n).arc_length_m);
  }
  EXPECT_NEAR(g.node(lane.last_node()).arc_length_m, 17.8, 1e-9);
  EXPECT_NEAR(g.node(lane.first_node).heading_rad, 0.0, 1e-9);
  EXPECT_NEAR(g.node(lane.last_node()).heading_rad, std::numbers::pi / 2, 1e-9);
}

TEST(LaneGraph, CoarserSpacingMeansFewerNodes) {
  const auto spec = straight_lane("L", "L", 0, {0, 0}, {100, 0});
  EXPECT_EQ(LaneGraph::build({spec}, {}, {}, "s", {.max_node_spacing_m = 1.0}).nodes().size(), 101u);
  EXPECT_EQ(LaneGraph::build({spec}, {}, {}, "s", {.max_node_spacing_m = 2.5}).nodes().size(), 41u);
}

TEST(LaneGraph, NeighboursAndChangePermissions) {
  const LaneGraph g = two_lane_road();
  EXPECT_EQ(g.lane(0).left.lane, 1u);
  EXPECT_TRUE(g.lane(0).left.permitted.contains(AgentClass::vehicle));
  EXPECT_EQ(g.lane(1).right.lane, 0u);
  EXPECT_EQ(g.lane(0).right.lane, kNoId);
  EXPECT_EQ(g.lane(1).left.lane, kNoId);  // W_0 is on another edge: opposite, not a neighbour
  EXPECT_EQ(g.lane(1).opposites, std::vector<LaneId>{2});
  EXPECT_EQ(g.counts().lane_change_links, 2u);

  const LaneGraph restricted = two_lane_road(ClassSet::of(AgentClass::cyclist));
  EXPECT_FALSE(restricted.lane(0).left.permitted.contains(AgentClass::vehicle));
  EXPECT_TRUE(restricted.lane(1).right.permitted.contains(AgentClass::vehicle));
  EXPECT_EQ(restricted.counts().lane_change_links, 1u);
}

TEST(LaneGraph, SuccessorsAndPredecessorsAreDeduplicated) {
  std::vector<LaneSpec> specs = {straight_lane("A_0", "A", 0, {0, 0}, {10, 0}),
                                 straight_lane("B_0", "B", 0, {10, 0}, {20, 0})};
  const LaneGraph g = LaneGraph::build(std::move(specs), {{0, 1}, {0, 1}}, {}, "ab");
  EXPECT_EQ(g.lane(0).successors, std::vector<LaneId>{1});
  EXPECT_EQ(g.lane(1).predecessors, std::vector<LaneId>{0});
  EXPECT_EQ(g.counts().successor_links, 1u);
}

TEST(LaneGraph, NearestNodesRespectClass) {
  std::vector<LaneSpec> specs = {straight_lane("road", "r", 0, {0, 0}, {50, 0}),
                                 straight_lane("walk", "w", 0, {0, 5}, {50, 5}, ClassSet::of(AgentClass::pedestrian))};
  const LaneGraph g = LaneGraph::build(std::move(specs), {}, {}, "two");
  const auto veh = g.nearest_nodes({20.2, 4.0}, 3, AgentClass::vehicle);
  ASSERT_EQ(veh.size(), 3u);
  EXPECT_EQ(g.node(veh[0].node).lane, 0u);
  EXPECT_NEAR(veh[0].distance_m, std::hypot(0.2, 4.0), 1e-9);
  EXPECT_LE(veh[0].distance_m, veh[1].distance_m);
  const auto ped = g.nearest_nodes({20.2, 4.0}, 1, AgentClass::pedestrian);
  ASSERT_EQ(ped.size(), 1u);
  EXPECT_EQ(g.node(ped[0].node).lane, 1u);
  EXPECT_TRUE(g.nearest_nodes({0, 0}, 1, AgentClass::cyclist).empty());
}

TEST(LaneGraph, NodeLookupByArcLengthAndPoint) {
  const LaneGraph g = two_lane_road();
  const NodeId n = g.node_at(0, 42.4);
  EXPECT_EQ(g.node(n).lane, 0u);
  EXPECT_NEAR(g.node(n).arc_length_m, 42.0, 1e-9);
  EXPECT_EQ(g.node_at(0, -5), g.lane(0).first_node);
  EXPECT_EQ(g.node_at(0, 1e6), g.lane(0).last_node());
  // The nearest node on the left neighbour to E_0's node at 42 m is E_1's node at 42 m.
  const NodeId m = g.nearest_node_on_lane(1, g.node(n).position);
  EXPECT_NEAR(g.node(m).arc_length_m, 42.0, 1e-9);
  EXPECT_NEAR(g.node(m).position.y(), 3.2, 1e-9);
}

TEST(LaneGraph, DrivableAreaIsTheLanePolygon) {
  const LaneGraph g = two_lane_road();
  EXPECT_TRUE(g.is_drivable({50, 0}));
  EXPECT_TRUE(g.is_drivable({50, -1.55}));   // inside the 3.2 m lane
  EXPECT_FALSE(g.is_drivable({50, -1.65}));  // just outside its right edge
  EXPECT_TRUE(g.is_drivable({50, 8.0}));     // the opposite lane is drivable too
  EXPECT_FALSE(g.is_drivable({50, 8.1}));
  EXPECT_FALSE(g.is_drivable({-3, 0}));      // beyond the lane's end, outside its round cap
  EXPECT_NEAR(*g.distance_to_vehicle_centreline_m({50.3, -1.0}, 5.0), 1.0, 1e-9);
  EXPECT_FALSE(g.distance_to_vehicle_centreline_m({50, -30}, 5.0).has_value());
}

TEST(LaneGraph, RejectsBadLanesNamingThem) {
  auto one_point = straight_lane("broken_0", "broken", 0, {0, 0}, {1, 0});
  one_point.shape = {{3, 4}};
  one_point.source_line = 17;
  try {
    LaneGraph::build({one_point}, {}, {}, "map.net.xml");
    FAIL() << "expected MapError";
  } catch (const MapError& e) {
    EXPECT_NE(std::string(e.what()).find("map.net.xml:17: lane 'broken_0'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("1 point"), std::string::npos) << e.what();
  }
  auto narrow = straight_lane("n_0", "n", 0, {0, 0}, {1, 0});
  narrow.width_m = 0;
  EXPECT_THROW(LaneGraph::build({narrow}, {}, {}, "m"), MapError);
  auto a = straight_lane("dup", "d", 0, {0, 0}, {1, 0});
  EXPECT_THROW(LaneGraph::build({a, a}, {}, {}, "m"), MapError);
  EXPECT_THROW(LaneGraph::build({a}, {{0, 5}}, {}, "m"), MapError);
  EXPECT_THROW(LaneGraph::build({a}, {}, {}, "m", {.max_node_spacing_m = 0.0}), MapError);
}

TEST(LaneGraph, AnAbsurdlyLongLaneIsRefusedBeforeAnyNodeIsMade) {
  // tests/fuzz/fuzz_net found it: one coordinate 75,000 km out made a net
  // ask for 75 million nodes (gigabytes) before anything checked it.
  auto far = straight_lane("far_0", "far", 0, {0, 0}, {0, 7.5e7});
  far.source_line = 9;
  try {
    LaneGraph::build({far}, {}, {}, "fuzz.net.xml");
    FAIL() << "expected MapError";
  } catch (const MapError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("more than the 20000000 allowed"), std::string::npos) << what;
    EXPECT_NE(what.find("fuzz.net.xml:9: lane 'far_0'"), std::string::npos) << what;
  }
  // The same lane within a raised limit builds: the limit, not the shape, refused it.
  auto near = straight_lane("near_0", "near", 0, {0, 0}, {0, 5.0e3});
  EXPECT_THROW(LaneGraph::build({near}, {}, {}, "m", {.max_node_spacing_m = 1.0, .max_nodes = 1000}), MapError);
  EXPECT_EQ(LaneGraph::build({near}, {}, {}, "m", {.max_node_spacing_m = 1.0, .max_nodes = 10000}).lanes().size(), 1u);
}

TEST(LaneGraph, AngleDifferenceWraps) {
  EXPECT_NEAR(angle_difference_rad(0.1, -0.1), 0.2, 1e-12);
  EXPECT_NEAR(angle_difference_rad(std::numbers::pi - 0.1, -std::numbers::pi + 0.1), -0.2, 1e-12);
  EXPECT_NEAR(angle_difference_rad(std::numbers::pi, 0.0), std::numbers::pi, 1e-12);
}

}  // namespace
}  // namespace intentloop
