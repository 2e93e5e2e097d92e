// Baselines and scoring: the Predictor interface, constant velocity scoring zero
// on constant-velocity motion, and the eval command cross-checked by numpy.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "bridge/process.hpp"
#include "bridge/scoring.hpp"
#include "bridge/sumo_net.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

// A vehicle at 12 m/s heading 30 degrees, history and future exactly constant velocity.
Sample constant_velocity_sample() {
  Sample s;
  s.agent_id = "cv";
  const double h = 0.5235987755982988, v = 12.0;
  auto state = [&](double t) {
    StateRow r;
    r.x_m = static_cast<float>(100 + v * t * std::cos(h));
    r.y_m = static_cast<float>(50 + v * t * std::sin(h));
    r.heading_rad = static_cast<float>(h);
    r.vx_mps = static_cast<float>(v * std::cos(h));
    r.vy_mps = static_cast<float>(v * std::sin(h));
    r.speed_mps = static_cast<float>(v);
    r.length_m = 4.5f;
    r.width_m = 1.8f;
    return r;
  };
  for (int i = 0; i < kHistorySteps; ++i) {
    s.track.history[static_cast<std::size_t>(i)] = state(0.1 * (i - 10));
    s.track.history_valid[static_cast<std::size_t>(i)] = 1;
  }
  for (int i = 0; i < kFutureSteps; ++i) {
    s.future[static_cast<std::size_t>(i)] = state(0.1 * (i + 1));
    s.future_valid[static_cast<std::size_t>(i)] = 1;
  }
  return s;
}

TEST(Scoring, ConstantVelocityScoresZeroOnConstantVelocityMotion) {
  const Sample s = constant_velocity_sample();
  for (const auto& predictor : {make_constant_velocity(), make_ctra()}) {
    const TargetPrediction r = predict_alone(*predictor, history_of(s));
    ASSERT_EQ(r.modes.size(), 1u) << predictor->name();
    const MotionMetrics m = evaluate_motion({object_of(s, r)});
    for (std::size_t h = 0; h < 3; ++h) {
      EXPECT_LT(m.cells[0][h].min_ade_m, 1e-3) << predictor->name();
      EXPECT_LT(m.cells[0][h].min_fde_m, 1e-3) << predictor->name();
      EXPECT_EQ(m.cells[0][h].miss_rate, 0.0);
      EXPECT_EQ(m.cells[0][h].map, 1.0);
    }
  }
}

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

TEST(Scoring, CtraFollowsATurn) {
  // Constant yaw rate 0.2 rad/s at 8 m/s in the history: CTRA keeps turning, CV does not.
  Sample s;
  for (int i = 0; i < kHistorySteps; ++i) {
    const double t = 0.1 * (i - 10), h = 0.2 * t;
    StateRow& r = s.track.history[static_cast<std::size_t>(i)];
    r.x_m = static_cast<float>(40.0 * std::sin(h));
    r.y_m = static_cast<float>(40.0 * (1 - std::cos(h)));
    r.heading_rad = static_cast<float>(h);
    r.speed_mps = 8.0f;
    s.track.history_valid[static_cast<std::size_t>(i)] = 1;
  }
  const auto ctra = predict_alone(*make_ctra(), history_of(s)).modes[0].xy.back();
  const double h8 = 0.2 * 8.0;
  EXPECT_NEAR(ctra.x(), 40.0 * std::sin(h8), 0.5);
  EXPECT_NEAR(ctra.y(), 40.0 * (1 - std::cos(h8)), 0.5);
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

class Eval : public ::testing::Test {
 protected:
  test::ScratchDir dir{"eval"};
  ProcessResult cli(const std::vector<std::string>& args) {
    std::vector<std::string> argv = {INTENTLOOP_CLI};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_process(argv, {.check = false});
  }
  std::filesystem::path record() {
    const auto scenario = test::write_text(dir.path(), "s.yaml", R"(name: evaltest
network: {generate: grid, size: 3, block_length: 100, lanes: 2, sidewalks: true, crossings: true, turnarounds: false}
demand:
  vehicle: {period: 1.2}
  cyclist: {period: 6.0}
  pedestrian: {period: 3.0}
duration: 40
warmup: 2
)");
    const auto out = dir / "data.h5";
    const ProcessResult r = cli({"record", scenario.string(), "-o", out.string(), "--cache", (dir / "cache").string(), "-q"});
    EXPECT_EQ(r.exit_code, 0) << r.stderr_text;
    return out;
  }
};

TEST_F(Eval, AllBaselinesAndIntentModesAndANumpyCrossCheck) {
  const auto data = record();
  std::vector<std::string> dirs;
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"cv", "static"}, {"ctra", "static"}, {"intent-kinematic", "static"}, {"intent-kinematic", "dynamic"}, {"intent-kinematic", "mixed"}};
  for (const auto& [predictor, intents] : runs) {
    const auto out = dir / (predictor + "-" + intents);
    const bool full = predictor == "intent-kinematic" && intents == "mixed";
    std::vector<std::string> args = {"eval", data.string(), "-o", out.string(), "--predictor", predictor, "--intents", intents, "-q"};
    if (full) args.push_back("--dump-predictions");
    else args.push_back("--no-plots");
    const ProcessResult r = cli(args);
    ASSERT_EQ(r.exit_code, 0) << predictor << " " << intents << ": " << r.stderr_text;
    const auto metrics = nlohmann::json::parse(std::ifstream(out / "metrics.json"));
    EXPECT_GT(metrics["samples"].get<int>(), 100);
    EXPECT_TRUE(metrics["overall"]["min_fde_m"].is_number());
    for (const char* c : {"vehicle", "pedestrian"}) {
      for (const char* h : {"3s", "5s", "8s"}) EXPECT_TRUE(metrics["classes"][c][h]["miss_rate"].is_number()) << c << h;
    }
    EXPECT_TRUE(metrics["by_violation"].contains("none"));
    EXPECT_EQ(metrics["buckets"], "2024");
    // One CSV row per sample, and a report with the paper's tables.
    std::ifstream csv(out / "samples.csv");
    std::size_t lines = 0;
    for (std::string line; std::getline(csv, line);) ++lines;
    EXPECT_EQ(lines, metrics["samples"].get<std::size_t>() + 1);
    const std::string report = test::read_bytes(out / "report.md");
    for (const char* section : {"## Overall", "## Per class", "## Per class and horizon", "## Per violation type"}) {
      EXPECT_NE(report.find(section), std::string::npos) << section;
    }
    if (full) {
      for (const char* png : {"deviation_curve.png", "horizons.png", "scene_1.png"}) {
        EXPECT_TRUE(std::filesystem::exists(out / png)) << png;
      }
      const auto script = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "tests/tools/check_metrics.py";
      const ProcessResult check = run_process({system_python(), script.string(), (out / "predictions.h5").string(),
                                               (out / "metrics.json").string()},
                                              {.check = false});
      EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;
      EXPECT_NE(check.stdout_text.find("ok"), std::string::npos) << check.stdout_text;
      // Agents too young to be targets are in the scenes, as obstacles for the overlap rate.
      EXPECT_EQ(check.stdout_text.find(" 0 context"), std::string::npos) << check.stdout_text;
      // mAP and its scene-bootstrap interval, recomputed with numpy from samples.csv.
      const auto map_script = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "tests/tools/check_map.py";
      const ProcessResult map_check = run_process({system_python(), map_script.string(), out.string()}, {.check = false});
      EXPECT_EQ(map_check.exit_code, 0) << map_check.stdout_text << map_check.stderr_text;
      const auto& map_ci = metrics["overall"]["ci95"]["map"];
      ASSERT_TRUE(map_ci.is_array()) << metrics["overall"].dump();
      EXPECT_LT(map_ci[0].get<double>(), map_ci[1].get<double>());
      EXPECT_TRUE(metrics["classes"]["vehicle"]["8s"]["ci95"]["map"].is_array());
    }
    dirs.push_back(out.string());
  }
  // The older bucket rules, which MTR's numbers used, on request; the report says so.
  const auto mtr = dir / "cv-mtr";
  const ProcessResult older = cli({"eval", data.string(), "-o", mtr.string(), "--predictor", "cv", "--buckets", "mtr", "--no-plots", "-q"});
  ASSERT_EQ(older.exit_code, 0) << older.stderr_text;
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(mtr / "metrics.json"))["buckets"], "mtr");
  EXPECT_NE(test::read_bytes(mtr / "report.md").find("classifier MTR used"), std::string::npos);
  EXPECT_NE(cli({"eval", data.string(), "-o", (dir / "bad").string(), "--buckets", "2019"}).exit_code, 0);
  std::vector<std::string> args = {"report"};
  args.insert(args.end(), dirs.begin(), dirs.end());
  args.insert(args.end(), {"-o", (dir / "compare.md").string()});
  const ProcessResult r = cli(args);
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const std::string text = test::read_bytes(dir / "compare.md");
  EXPECT_NE(text.find("intent-kinematic / dynamic"), std::string::npos);
  EXPECT_NE(text.find("vehicle 8s"), std::string::npos);
}

TEST_F(Eval, DatasetEvaluatesWithoutTheCacheAndRefusesADamagedNet) {
  const auto recorded = record();
  const auto moved = dir / "elsewhere" / "data.h5";
  std::filesystem::create_directories(moved.parent_path());
  std::filesystem::rename(recorded, moved);
  std::filesystem::remove_all(dir / "cache");  // the recorded net_file is gone
  const auto ok = dir / "ok";
  const ProcessResult r = cli({"eval", moved.string(), "-o", ok.string(), "--predictor", "intent-kinematic", "--intents", "dynamic",
                               "--no-plots", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  EXPECT_GT(nlohmann::json::parse(std::ifstream(ok / "metrics.json"))["samples"].get<int>(), 100);
  // One byte of the embedded net changed: the hash check names the net.
  const ProcessResult damage = run_process(
      {system_python(), "-c",
       "import h5py,sys; f=h5py.File(sys.argv[1],'r+'); h=f['runs/net_hash'][0].decode(); d=f['nets/'+h]; "
       "d[1000]=d[1000]^1; print(h)",
       moved.string()});
  const std::string hash = damage.stdout_text.substr(0, 16);
  const auto bad = dir / "bad";
  const ProcessResult refused = cli({"eval", moved.string(), "-o", bad.string(), "--no-plots", "-q"});
  EXPECT_NE(refused.exit_code, 0);
  for (const std::string& fragment : {std::string("data.h5"), "/nets/" + hash, std::string("damaged")}) {
    EXPECT_NE(refused.stderr_text.find(fragment), std::string::npos) << refused.stderr_text;
  }
  EXPECT_FALSE(std::filesystem::exists(bad / "metrics.json"));
}

TEST_F(Eval, BadInputFailsCleanly) {
  const auto junk = test::write_text(dir.path(), "junk.h5", "not hdf5");
  const ProcessResult r = cli({"eval", junk.string(), "-o", (dir / "out").string(), "-q"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("junk.h5"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "metrics.json"));
  const ProcessResult rep = cli({"report", (dir / "nothing").string(), "-o", (dir / "c.md").string()});
  EXPECT_NE(rep.exit_code, 0);
  EXPECT_FALSE(std::filesystem::exists(dir / "c.md"));
}

}  // namespace
}  // namespace intentloop
