// Baselines and scoring: the Predictor interface, constant velocity scoring zero
// on constant-velocity motion, and the eval command cross-checked by numpy.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {
TEST(Baselines, ThreadsSplitAScenesTargetsIntoTheSameBytes) {
  test::ScratchDir dir{"threads"};
  const SumoNet net = load_sumo_net(test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "-L", "2"}));
  const IntentGenerator generator(net.graph, default_static_intents());
  // A vehicle on every third lane, 11 history steps along its nodes.
  Scene scene;
  for (std::size_t l = 0; l < net.graph.lanes().size(); l += 3) {
    const Lane& lane = net.graph.lanes()[l];
    if (lane.node_count < 12) continue;
    AgentHistory a;
    a.id = "veh" + std::to_string(l);
    a.length_m = 4.5;
    a.width_m = 1.8;
    for (std::size_t k = 0; k < kHistorySteps; ++k) {
      const LaneNode& n = net.graph.node(lane.first_node + static_cast<NodeId>(k));
      a.xy[k] = n.position;
      a.heading_rad[k] = n.heading_rad;
      a.speed_mps[k] = 8.0;
      a.valid[k] = true;
    }
    scene.targets.push_back(scene.agents.size());
    scene.agents.push_back(a);
  }
  ASSERT_GE(scene.targets.size(), 6u);
  const auto one = make_predictor("intent-kinematic", generator, IntentMode::mixed, 1)->predict(scene);
  const auto three = make_predictor("intent-kinematic", generator, IntentMode::mixed, 3)->predict(scene);
  ASSERT_EQ(one.size(), three.size());
  for (std::size_t t = 0; t < one.size(); ++t) {
    EXPECT_EQ(one[t].agent, three[t].agent);
    ASSERT_EQ(one[t].modes.size(), three[t].modes.size());
    for (std::size_t m = 0; m < one[t].modes.size(); ++m) {
      EXPECT_EQ(one[t].modes[m].xy, three[t].modes[m].xy);
      EXPECT_EQ(one[t].modes[m].score, three[t].modes[m].score);
    }
    ASSERT_TRUE(one[t].intents && three[t].intents);
    EXPECT_EQ(one[t].intents->points, three[t].intents->points);
  }
}

TEST(Scoring, IntentKinematicGivesSixRankedSeparatedModes) {
  test::ScratchDir dir("scoring");
  const SumoNet net = load_sumo_net(test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "-L", "2"}));
  const IntentGenerator gen(net.graph, default_static_intents());
  // On A2A1_0 (x = -4.8, heading south) at 10 m/s.
  AgentHistory h;
  for (int i = 0; i < kHistorySteps; ++i) {
    h.xy[static_cast<std::size_t>(i)] = {-4.8, 160.0 + 1.0 * (10 - i)};
    h.heading_rad[static_cast<std::size_t>(i)] = -1.5707963267948966;
    h.speed_mps[static_cast<std::size_t>(i)] = 10.0;
    h.valid[static_cast<std::size_t>(i)] = true;
  }
  for (IntentMode mode : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed}) {
    const auto predictor = make_intent_kinematic(gen, mode);
    const TargetPrediction r = predict_alone(*predictor, h);
    ASSERT_EQ(r.modes.size(), 6u);
    ASSERT_TRUE(r.intents.has_value());
    EXPECT_EQ(r.intents->mode_used, mode);
    for (std::size_t i = 1; i < r.modes.size(); ++i) EXPECT_GE(r.modes[i - 1].score, r.modes[i].score);
    for (std::size_t i = 0; i < r.modes.size(); ++i) {
      for (std::size_t j = i + 1; j < r.modes.size(); ++j) {
        EXPECT_GE((r.modes[i].xy.back() - r.modes[j].xy.back()).norm(), 2.5) << to_string(mode);
      }
      // Every mode starts where the agent is, moving along its heading.
      EXPECT_LT((r.modes[i].xy[0] - h.xy.back()).norm(), 2.0);
    }
  }
}

TEST(Scoring, AScenePredictsEveryTargetInOneCallWithProbabilities) {
  test::ScratchDir dir("scene");
  const SumoNet net = load_sumo_net(test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "-L", "2"}));
  const IntentGenerator gen(net.graph, default_static_intents());
  auto agent = [](const std::string& id, Eigen::Vector2d at, double heading, double speed) {
    AgentHistory h;
    h.id = id;
    const Eigen::Vector2d forward(std::cos(heading), std::sin(heading));
    for (int i = 0; i < kHistorySteps; ++i) {
      h.xy[static_cast<std::size_t>(i)] = at - speed * 0.1 * (10 - i) * forward;
      h.heading_rad[static_cast<std::size_t>(i)] = heading;
      h.speed_mps[static_cast<std::size_t>(i)] = speed;
      h.valid[static_cast<std::size_t>(i)] = true;
    }
    return h;
  };
  // Two targets and a neighbour that is not one, in a scene with an ego.
  Scene scene;
  scene.agents = {agent("a", {-4.8, 160.0}, -1.5707963267948966, 10.0), agent("neighbour", {20.0, -4.8}, 0.0, 5.0),
                  agent("b", {4.8, 40.0}, 1.5707963267948966, 8.0)};
  scene.targets = {2, 0};
  scene.ego = 1;
  for (const auto& predictor : {make_constant_velocity(), make_ctra(), make_intent_kinematic(gen, IntentMode::mixed)}) {
    const std::vector<TargetPrediction> out = predictor->predict(scene);
    ASSERT_EQ(out.size(), 2u) << predictor->name();
    for (std::size_t k = 0; k < out.size(); ++k) {
      EXPECT_EQ(out[k].agent, scene.targets[k]);
      ASSERT_FALSE(out[k].modes.empty());
      EXPECT_LE(out[k].modes.size(), 6u);
      double total = 0.0;
      for (const Trajectory& m : out[k].modes) total += m.score;
      EXPECT_NEAR(total, 1.0, 1e-12) << predictor->name();
      // The baselines see each target alone: the same as asking for it alone.
      const TargetPrediction alone = predict_alone(*predictor, scene.agents[scene.targets[k]]);
      ASSERT_EQ(alone.modes.size(), out[k].modes.size());
      for (std::size_t m = 0; m < alone.modes.size(); ++m) {
        EXPECT_EQ(alone.modes[m].xy.back(), out[k].modes[m].xy.back());
        EXPECT_DOUBLE_EQ(alone.modes[m].score, out[k].modes[m].score);
      }
    }
    EXPECT_EQ(out[0].intents.has_value(), predictor->name() == "intent-kinematic");
  }
}
}  // namespace
}  // namespace intentloop
