// intentloop's DDS messages over real Cyclone DDS, in one process: the map
// (to a reader that joins late), scenes and predictions, bad samples, and the
// loopback-only sockets.

#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "bridge/dds/endpoint.hpp"
#include "bridge/dds/messages.hpp"
#include "tests/support/dds.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

using namespace std::chrono_literals;

AgentHistory walker(const std::string& id, double x, AgentClass c) {
  AgentHistory a;
  a.id = id;
  a.agent_class = c;
  a.vclass = c == AgentClass::pedestrian ? VClass::pedestrian : VClass::bus;
  a.length_m = 12.0;
  a.width_m = 2.5;
  for (std::size_t k = 0; k < kHistorySteps; ++k) {
    a.xy[k] = {x + 0.5 * static_cast<double>(k), -3.0 + 0.1 * static_cast<double>(k)};
    a.heading_rad[k] = 0.1 * static_cast<double>(k);
    a.speed_mps[k] = 5.0;
    a.valid[k] = k > 2;
  }
  return a;
}

class Dds : public ::testing::Test {
 protected:
  test::ScratchDir dir{"dds"};
  dds::DomainOptions domain{.domain_id = test::dds_test_domain()};
};

TEST_F(Dds, TheMapReachesAReaderThatJoinsLateAndRebuildsTheSameGraph) {
  const SumoNet net = load_sumo_net(test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "-L", "2", "-j", "traffic_light"}));
  const dds::MapContent content = dds::map_content_of(net, "run-1", "abc");
  dds::Participant bridge(domain);
  dds::Writer<intentloop_msg_LaneMap> writer(bridge, intentloop_msg_LaneMap_desc, dds::kMapTopic, dds::Durability::transient_local);
  const dds::LaneMapMessage message(content);
  writer.write(message.get());
  // A reader created after the write still gets it (TRANSIENT_LOCAL).
  dds::Participant predictor(domain);
  dds::Reader<intentloop_msg_LaneMap> reader(predictor, intentloop_msg_LaneMap_desc, dds::kMapTopic, dds::Durability::transient_local);
  std::optional<dds::MapContent> received;
  ASSERT_TRUE(reader.take(5000ms, [&](const intentloop_msg_LaneMap& m) { received = dds::map_content_from(m); }));
  EXPECT_EQ(received->run_id, "run-1");
  EXPECT_EQ(received->signal_links.size(), content.signal_links.size());
  EXPECT_GT(received->signal_links.size(), 10u);
  const LaneGraph rebuilt = dds::lane_graph_of(*received);
  const LaneGraph& g = net.graph;
  ASSERT_EQ(rebuilt.lanes().size(), g.lanes().size());
  ASSERT_EQ(rebuilt.nodes().size(), g.nodes().size());
  for (NodeId n = 0; n < g.nodes().size(); ++n) {
    ASSERT_EQ(rebuilt.node(n).position, g.node(n).position) << n;
    ASSERT_EQ(rebuilt.node(n).heading_rad, g.node(n).heading_rad) << n;
  }
  for (LaneId l = 0; l < g.lanes().size(); ++l) {
    EXPECT_EQ(rebuilt.lane(l).id, g.lane(l).id);
    EXPECT_EQ(rebuilt.lane(l).vclasses, g.lane(l).vclasses);
    EXPECT_EQ(rebuilt.lane(l).successors, g.lane(l).successors);
    EXPECT_EQ(rebuilt.lane(l).left.vclasses, g.lane(l).left.vclasses) << g.lane(l).id;
    EXPECT_EQ(rebuilt.lane(l).right.vclasses, g.lane(l).right.vclasses) << g.lane(l).id;
    EXPECT_EQ(rebuilt.lane(l).speed_limit_mps, g.lane(l).speed_limit_mps);
  }
}

TEST_F(Dds, ScenesAndPredictionsRoundTrip) {
  dds::MapContent map;
  map.signal_links = {{0, 1, "J1", 0}, {2, 3, "J1", 1}};
  Scene scene;
  scene.time_s = 12.3;
  scene.agents = {walker("veh1", 10.0, AgentClass::vehicle), walker("ped0", -4.0, AgentClass::pedestrian)};
  scene.targets = {1, 0};
  scene.ego = 0;
  dds::Participant p(domain);
  dds::Writer<intentloop_msg_Scene> scenes_out(p, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_);
  dds::Reader<intentloop_msg_Scene> scenes_in(p, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_);
  ASSERT_TRUE(scenes_out.wait_for_match(5000ms));
  const dds::SceneMessage sent(scene, "run-1", 123, "rG");
  scenes_out.write(sent.get());
  std::optional<dds::ReceivedScene> got;
  ASSERT_TRUE(scenes_in.take(5000ms, [&](const intentloop_msg_Scene& m) { got = dds::scene_from(m, map); }));
  EXPECT_EQ(got->step, 123u);
  EXPECT_EQ(got->scene.time_s, 12.3);
  EXPECT_EQ(got->scene.targets, scene.targets);
  EXPECT_EQ(got->scene.ego, scene.ego);
  ASSERT_EQ(got->scene.agents.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const AgentHistory &a = scene.agents[i], &b = got->scene.agents[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.agent_class, b.agent_class);
    EXPECT_EQ(a.vclass, b.vclass);
    EXPECT_EQ(a.xy, b.xy);
    EXPECT_EQ(a.heading_rad, b.heading_rad);
    EXPECT_EQ(a.valid, b.valid);
    EXPECT_FLOAT_EQ(static_cast<float>(a.length_m), static_cast<float>(b.length_m));
  }
  ASSERT_EQ(got->scene.signals.size(), 2u);
  EXPECT_EQ(got->scene.signals[1].state, 'G');
  EXPECT_EQ(got->scene.signals[1].from, 2u);

  TargetPrediction a;
  a.agent = 1;
  for (int m = 0; m < 3; ++m) {
    Trajectory t;
    for (std::size_t s = 0; s < kFutureSteps; ++s) t.xy[s] = {static_cast<double>(m), 0.1 * static_cast<double>(s)};
    t.score = m == 0 ? 0.5 : 0.25;
    a.modes.push_back(t);
  }
  Intents intents;
  intents.mode_used = IntentMode::dynamic;
  intents.fallback = FallbackReason::none;
  intents.points = Eigen::Matrix2Xd::Random(2, 64);
  a.intents = intents;
  TargetPrediction b;
  b.agent = 0;
  b.modes = {a.modes[2]};
  dds::Writer<intentloop_msg_Predictions> out(p, intentloop_msg_Predictions_desc, dds::kPredictionsTopic, dds::Durability::volatile_);
  dds::Reader<intentloop_msg_Predictions> in(p, intentloop_msg_Predictions_desc, dds::kPredictionsTopic, dds::Durability::volatile_);
  ASSERT_TRUE(out.wait_for_match(5000ms));
  const dds::PredictionsMessage answer({a, b}, "run-1", 123, "cv", 0.004);
  out.write(answer.get());
  std::optional<dds::ReceivedPredictions> back;
  ASSERT_TRUE(in.take(5000ms, [&](const intentloop_msg_Predictions& m) { back = dds::predictions_from(m, 2); }));
  ASSERT_EQ(back->targets.size(), 2u);
  EXPECT_EQ(back->predictor, "cv");
  EXPECT_EQ(back->targets[0].agent, 1u);
  ASSERT_EQ(back->targets[0].modes.size(), 3u);
  EXPECT_EQ(back->targets[0].modes[2].xy, a.modes[2].xy);
  EXPECT_EQ(back->targets[0].modes[1].score, 0.25);
  ASSERT_TRUE(back->targets[0].intents.has_value());
  EXPECT_EQ(back->targets[0].intents->mode_used, IntentMode::dynamic);
  EXPECT_EQ(back->targets[0].intents->points, intents.points);
  EXPECT_FALSE(back->targets[1].intents.has_value());
  // Nothing waiting: a take times out.
  EXPECT_FALSE(in.take(20ms, [](const intentloop_msg_Predictions&) {}));
}

TEST_F(Dds, BadSamplesAreRejectedNamingTheField) {
  const dds::MapContent map;
  Scene scene;
  scene.agents = {walker("veh1", 0.0, AgentClass::vehicle)};
  scene.targets = {0};
  auto rejects = [&](const dds::SceneMessage& m, const std::string& fragment) {
    try {
      dds::scene_from(m.get(), map);
      ADD_FAILURE() << "accepted, expected: " << fragment;
    } catch (const dds::MessageError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  Scene nan_state = scene;
  nan_state.agents[0].heading_rad[4] = std::numeric_limits<double>::quiet_NaN();
  rejects(dds::SceneMessage(nan_state, "r", 7, ""), "heading_rad[4] is not finite");
  Scene bad_target = scene;
  bad_target.targets = {3};
  rejects(dds::SceneMessage(bad_target, "r", 7, ""), "targets[0] names no agent");
  rejects(dds::SceneMessage(scene, "r", 7, "rr"), "signal_states has 2 entries, expected 0");
  // A sample whose sequences disagree in length.
  dds::SceneMessage short_x(scene, "r", 7, "");
  intentloop_msg_Scene broken = short_x.get();
  broken.x_m._length = 5;
  try {
    dds::scene_from(broken, map);
    ADD_FAILURE() << "accepted a short x_m";
  } catch (const dds::MessageError& e) {
    EXPECT_NE(std::string(e.what()).find("step 7: x_m has 5 entries, expected 11"), std::string::npos) << e.what();
  }
  // Oversized scenes.
  Scene huge;
  huge.agents.assign(dds::kMaxSceneAgents + 1, walker("x", 0.0, AgentClass::vehicle));
  rejects(dds::SceneMessage(huge, "r", 7, ""), "at most 4096");
}

TEST_F(Dds, APredictorNodeInAnotherProcessAnswersScenesAndSurvivesBadOnes) {
  const SumoNet net = load_sumo_net(test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "-L", "2", "-j", "traffic_light"}));
  const dds::MapContent content = dds::map_content_of(net, "run-7", "hash");
  dds::Participant bridge(domain);
  // The map goes out before the predictor exists: it must still get it.
  dds::Writer<intentloop_msg_LaneMap> maps(bridge, intentloop_msg_LaneMap_desc, dds::kMapTopic, dds::Durability::transient_local);
  const dds::LaneMapMessage map_message(content);
  maps.write(map_message.get());
  dds::Writer<intentloop_msg_Scene> scenes(bridge, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_);
  dds::Reader<intentloop_msg_Predictions> answers(bridge, intentloop_msg_Predictions_desc, dds::kPredictionsTopic,
                                                  dds::Durability::volatile_);
  const auto log = dir / "node.log";
  test::ChildProcess node({INTENTLOOP_CLI, "predictor", "serve", "--predictor", "intent-kinematic", "--intents", "dynamic",
                           "--static", "builtin", "--domain", std::to_string(domain.domain_id)},
                          log.string());
  ASSERT_TRUE(scenes.wait_for_match(20000ms)) << "the node's scene reader";
  ASSERT_TRUE(answers.wait_for_match(20000ms)) << "the node's prediction writer";
  // Two vehicles on the grid's lanes and a pedestrian.
  Scene scene;
  auto on_lane = [&](const std::string& id, const std::string& lane, AgentClass c) {
    const LaneGraph& g = net.graph;
    const Lane& l = g.lane(*g.find_lane(lane));
    AgentHistory a = walker(id, 0.0, c);
    for (std::size_t k = 0; k < kHistorySteps; ++k) {
      const LaneNode& n = g.node(l.first_node + static_cast<NodeId>(10 + k));
      a.xy[k] = n.position;
      a.heading_rad[k] = n.heading_rad;
      a.valid[k] = true;
    }
    return a;
  };
  scene.agents = {on_lane("car", "A0A1_0", AgentClass::vehicle), on_lane("bus", "B1B2_1", AgentClass::vehicle),
                  walker("ped", 30.0, AgentClass::pedestrian)};
  scene.targets = {0, 1, 2};
  std::string lights(content.signal_links.size(), 'r');
  auto ask = [&](const Scene& s, std::uint64_t step, std::chrono::milliseconds timeout) {
    scenes.write(dds::SceneMessage(s, "run-7", step, lights).get());
    std::optional<dds::ReceivedPredictions> got;
    answers.take(timeout, [&](const intentloop_msg_Predictions& m) { got = dds::predictions_from(m, s.agents.size()); });
    return got;
  };
  const auto got = ask(scene, 1, 20000ms);
  ASSERT_TRUE(got.has_value()) << "no answer; node log:\n" << std::ifstream(log).rdbuf();
  EXPECT_EQ(got->step, 1u);
  EXPECT_EQ(got->predictor, "intent-kinematic");
  // The same predictor in this process, on the graph rebuilt from the map, says the same.
  const LaneGraph graph = dds::lane_graph_of(content);
  const IntentGenerator generator(graph, default_static_intents());
  const std::vector<TargetPrediction> here = make_predictor("intent-kinematic", generator, IntentMode::dynamic)->predict(scene);
  ASSERT_EQ(got->targets.size(), here.size());
  for (std::size_t k = 0; k < here.size(); ++k) {
    ASSERT_EQ(got->targets[k].modes.size(), here[k].modes.size());
    for (std::size_t m = 0; m < here[k].modes.size(); ++m) {
      EXPECT_EQ(got->targets[k].modes[m].xy, here[k].modes[m].xy);
      EXPECT_EQ(got->targets[k].modes[m].score, here[k].modes[m].score);
    }
    ASSERT_TRUE(got->targets[k].intents.has_value());
    EXPECT_EQ(got->targets[k].intents->mode_used, here[k].intents->mode_used);
    EXPECT_EQ(got->targets[k].intents->points, here[k].intents->points);
  }
  EXPECT_EQ(got->targets[0].intents->mode_used, IntentMode::dynamic) << "the car is on its lane";
  // A NaN state is refused with a log line naming the field; the node keeps serving.
  Scene bad = scene;
  bad.agents[1].xy[3].x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(ask(bad, 2, 1500ms).has_value());
  const auto again = ask(scene, 3, 20000ms);
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->step, 3u);
  // A scene of a new run that comes before its run's map waits for the map.
  scenes.write(dds::SceneMessage(scene, "run-8", 4, lights).get());
  std::optional<dds::ReceivedPredictions> early;
  answers.take(500ms, [&](const intentloop_msg_Predictions& m) { early = dds::predictions_from(m, scene.agents.size()); });
  EXPECT_FALSE(early.has_value()) << "answered run-8 with run-7's map";
  maps.write(dds::LaneMapMessage(dds::map_content_of(net, "run-8", "hash")).get());
  answers.take(20000ms, [&](const intentloop_msg_Predictions& m) { early = dds::predictions_from(m, scene.agents.size()); });
  ASSERT_TRUE(early.has_value()) << "the waiting scene was dropped; node log:\n" << std::ifstream(log).rdbuf();
  EXPECT_EQ(early->run_id, "run-8");
  EXPECT_EQ(early->step, 4u);
  // The node's own sockets: none on a non-loopback address.
  const auto sockets = test::own_inet_sockets(node.pid());
  EXPECT_FALSE(sockets.empty());
  for (const test::SocketAddress& a : sockets) EXPECT_TRUE(a.loopback() || a.wildcard()) << a.text;
  // It stops cleanly on SIGTERM, within a second.
  node.signal(SIGTERM);
  EXPECT_EQ(node.wait(1.0), 0);
  const std::string text = test::read_bytes(log);
  EXPECT_NE(text.find("rejected a scene: Scene of run 'run-7' step 2: x_m[14] is not finite"), std::string::npos) << text;
  EXPECT_NE(text.find("map of run 'run-7'"), std::string::npos) << text;
}

TEST_F(Dds, EverySocketIsOnLoopback) {
  // Cyclone 0.10 binds its unicast sockets to the wildcard address; what keeps
  // the traffic on lo is the interface it selects, and the one peer. So: no
  // socket bound to a non-loopback address, and Cyclone's own trace of our
  // configuration selects lo, turns multicast off and has 127.0.0.1 as peer.
  const auto trace = dir / "cyclone.log";
  std::string config = dds::loopback_config();
  config.insert(config.find("</Domain>"), "<Tracing><Verbosity>config</Verbosity><OutputFile>" + trace.string() + "</OutputFile></Tracing>");
  const auto config_file = test::write_text(dir.path(), "traced.xml", config);
  {
    dds::Participant p({.domain_id = domain.domain_id, .config_file = config_file});
    dds::Writer<intentloop_msg_Scene> w(p, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_);
    const std::vector<test::SocketAddress> sockets = test::own_inet_sockets(::getpid());
    ASSERT_FALSE(sockets.empty());
    for (const test::SocketAddress& s : sockets) EXPECT_TRUE(s.loopback() || s.wildcard()) << s.text;
  }
  const std::string log = test::read_bytes(trace);
  EXPECT_NE(log.find("selected interfaces: lo"), std::string::npos) << log.substr(0, 2000);
  EXPECT_NE(log.find("Domain/General/AllowMulticast/#text: false"), std::string::npos);
  EXPECT_NE(log.find("udp/127.0.0.1:"), std::string::npos) << "the peer";
}

}  // namespace
}  // namespace intentloop
