// The proposal planner (sim/ego/pdm_planner.hpp): the risk budget, the right
// of way's weight on violation modes, the emergency brake; and the right of
// way itself read from SUMO on a built priority junction.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>
#include <numbers>

#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/ego/pdm_planner.hpp"
#include "sim/ego/right_of_way.hpp"
#include "sim/ego/route_path.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {
// A priority junction C: the major road W-C-E (priority 3) and the given
// minor edges to and from S and N (priority 1), one lane each.
std::filesystem::path priority_junction(const std::filesystem::path& dir, const std::vector<std::string>& minor_edges, double speed_mps,
                                        const std::string& routes_xml, int duration_s, const std::string& network_keys = "") {
  std::string edges = "<edges>";
  auto add = [&](const std::string& id, int priority) {
    edges += "<edge id=\"" + id + "\" from=\"" + id.substr(0, 1) + "\" to=\"" + id.substr(1, 1) + "\" priority=\"" +
             std::to_string(priority) + "\" numLanes=\"1\" speed=\"" + std::to_string(speed_mps) + "\"/>";
  };
  add("WC", 3);
  add("CE", 3);
  for (const std::string& id : minor_edges) add(id, 1);
  return test::plain_road_scenario(dir,
                                   "<nodes><node id=\"W\" x=\"-150\" y=\"0\"/><node id=\"C\" x=\"0\" y=\"0\" type=\"priority\"/>"
                                   "<node id=\"E\" x=\"150\" y=\"0\"/><node id=\"S\" x=\"0\" y=\"-150\"/><node id=\"N\" x=\"0\" y=\"150\"/></nodes>",
                                   edges + "</edges>", routes_xml, duration_s, network_keys);
}

// A priority road W-E across a minor road S-N, one car on each, both
// approaching the junction: SUMO's request bits make the minor car yield.
TEST(RightOfWay, OnABuiltPriorityJunctionTheMinorRoadsCarYieldsToTheMajorRoadsAndViceVersa) {
  test::ScratchDir dir("right_of_way");
  const auto scenario = priority_junction(dir.path(), {"SC", "CN"}, 13.9,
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

// A pedestrian standing on a walking area or a footway waits to cross (at an
// unprioritised crossing SUMO's pedestrians wait for a gap; at a signal, for
// green): it yields to the ego. Walking, or standing on a crossing or a road,
// it does not. (On Bologna a waiting pedestrian beside the ego's path held the
// ego at a green light for 20-50 s in 3 of 10 seeds.)
TEST(RightOfWay, APedestrianStandingOffTheCarriagewayYieldsAndOneOnACrossingOrWalkingDoesNot) {
  test::ScratchDir dir("right_of_way_pedestrian");
  // netconvert guesses sidewalks and crossings on roads up to 13.89 m/s.
  const auto scenario = priority_junction(dir.path(), {"SC"}, 11.1,
                                          "<routes><vehicle id=\"car\" depart=\"0\"><route edges=\"WC CE\"/></vehicle></routes>", 20,
                                          ", enrich: {sidewalks: true, crossings: true}");
  const CompiledScenario c = build_scenario(load_scenario(scenario), 1, dir / "cache");
  const SumoNet net = load_sumo_net(c.net_file);
  auto session = open_session(c.sumocfg, {.backend = SumoBackend::libsumo});
  JunctionRules rules(net, *session);
  const LaneGraph& g = net.graph;
  std::string walkingarea, crossing, footway, road;
  for (const Lane& l : g.lanes()) {
    const bool vehicles = l.permitted.contains(AgentClass::vehicle);
    if (l.function == LaneFunction::walkingarea && walkingarea.empty()) walkingarea = l.id;
    if (l.function == LaneFunction::crossing && crossing.empty()) crossing = l.id;
    if (l.function == LaneFunction::normal && !vehicles && l.permitted.contains(AgentClass::pedestrian) && footway.empty()) footway = l.id;
    if (l.function == LaneFunction::normal && vehicles && road.empty()) road = l.id;
  }
  ASSERT_FALSE(walkingarea.empty() || crossing.empty() || footway.empty() || road.empty()) << walkingarea << crossing << footway << road;
  const auto rated = [&](const std::string& lane, double speed_mps) {
    AgentState a;
    a.id = "ped";
    a.agent_class = AgentClass::pedestrian;
    a.lane_id = lane;
    a.speed_mps = speed_mps;
    PredictedAgent as_agent;
    as_agent.id = a.id;
    return rules.rate(as_agent, a, std::nullopt, PlannerParams{});
  };
  EXPECT_EQ(rated(walkingarea, 0.0).right_of_way, RightOfWay::agent_yields) << walkingarea;
  EXPECT_FALSE(rated(walkingarea, 0.0).committed);
  EXPECT_EQ(rated(footway, 0.1).right_of_way, RightOfWay::agent_yields) << footway;
  EXPECT_EQ(rated(walkingarea, 1.2).right_of_way, RightOfWay::unrelated) << "walking";
  EXPECT_EQ(rated(crossing, 0.0).right_of_way, RightOfWay::unrelated) << crossing;
  EXPECT_EQ(rated(road, 0.0).right_of_way, RightOfWay::unrelated) << road;
  AgentState car;
  car.id = "car";
  car.lane_id = walkingarea;
  EXPECT_FALSE(rules.waits_off_the_carriageway(car)) << "only pedestrians";
}

// The room a lateral proposal may use, on a real netgenerate grid with two
// car lanes, a bike lane and a sidewalk each way: the car lane beside, never
// the bike lane or the sidewalk, and nothing beside inside the junction.
TEST(RouteLanes, TheRoomBesideIsTheCarLaneOfTheEgosDirectionWhereAskedAndNothingInsideAJunction) {
  test::ScratchDir dir("route_room");
  const auto net_file = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "--grid.length", "100", "-L", "2",
                                                            "--sidewalks.guess", "--bikelanes.guess", "--no-turnarounds"});
  const SumoNet net = load_sumo_net(net_file);
  RouteLanes route(net.graph, {"A0A1", "A1A2"});
  // The right car lane of A0A1 (the bike lane and the sidewalk below it).
  const Lane* right_car = nullptr;
  for (const Lane& l : net.graph.lanes()) {
    if (l.edge_id == "A0A1" && l.vclasses.contains(VClass::passenger) &&
        (l.right.lane == kNoId || !net.graph.lane(l.right.lane).vclasses.contains(VClass::passenger))) right_car = &l;
  }
  ASSERT_NE(right_car, nullptr);
  ASSERT_NE(right_car->left.lane, kNoId);
  const LaneId lane = *net.graph.find_lane(right_car->id);
  const Eigen::Vector2d start = right_car->shape.front() + Eigen::Vector2d(0.0, 5.0);
  const EgoPath path = route.path_ahead(lane, start, 150.0, VClass::passenger, true);
  // Without the next lanes, the lane's own half width on both sides.
  const EgoPath own_lane = route.path_ahead(lane, start, 150.0, VClass::passenger, false);
  for (const EgoPath::Point& q : own_lane.points()) {
    EXPECT_LE(std::max(q.left_room_m, q.right_room_m), 0.5 * 3.2 + 1e-9);
  }
  const double own_m = 0.5 * right_car->width_m, beside_m = own_m + net.graph.lane(right_car->left.lane).width_m;
  int on_edge = 0, in_junction = 0;
  for (const EgoPath::Point& q : path.points()) {
    if (&q == &path.points().back()) break;  // the route's end, where the next junction's lanes begin too
    const std::vector<NodeHit> hit = net.graph.nearest_nodes(q.xy, 1, VClass::passenger);
    ASSERT_FALSE(hit.empty());
    const Lane& l = net.graph.lane(net.graph.node(hit.front().node).lane);
    if (l.function == LaneFunction::internal) {
      ++in_junction;
      EXPECT_LE(q.left_room_m, 0.5 * l.width_m + 1e-9) << l.id;
      EXPECT_LE(q.right_room_m, 0.5 * l.width_m + 1e-9) << l.id;
    } else if (l.edge_id == "A0A1" && (q.xy - right_car->shape.back()).norm() > 1.0) {
      ++on_edge;
      EXPECT_NEAR(q.left_room_m, beside_m, 1e-9);
      EXPECT_NEAR(q.right_room_m, own_m, 1e-9) << "the bike lane is not the ego's";
    }
  }
  EXPECT_GT(on_edge, 0);
  EXPECT_GT(in_junction, 0);
}
}  // namespace
}  // namespace intentloop
