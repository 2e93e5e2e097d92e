// Adaptive intents (issue 33 item 3): which targets conform to the road
// graph, which predictor answers each, and the bundle file that names the two
// trained models.

#include <gtest/gtest.h>

#include <cmath>

#include "bridge/sumo/sumo_net.hpp"
#include "predictor/adaptive/adaptive.hpp"
#include "predictor/model/mtr.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

class Adaptive : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::ScratchDir("adaptive");
    net_ = new SumoNet(load_sumo_net(test::netgenerate(dir_->path(), "g", {"--grid", "--grid.number", "3", "-L", "2"})));
    generator_ = new IntentGenerator(net_->graph, default_static_intents());
  }
  static void TearDownTestSuite() {
    delete generator_;
    delete net_;
    delete dir_;
  }
  // Southbound on A2A1 (lane 0 at x = -4.8) at `speed_mps`, ending at y = `end_y_m`,
  // drifting `drift_m` west over the second.
  static AgentHistory southbound(double speed_mps, double drift_m = 0.0, AgentClass c = AgentClass::vehicle, double end_y_m = 160.0) {
    AgentHistory h;
    h.agent_class = c;
    h.vclass = c == AgentClass::pedestrian ? VClass::pedestrian : VClass::passenger;
    for (int i = 0; i < kHistorySteps; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const double before_s = (kHistorySteps - 1 - i) * kStepLength_s;
      h.xy[k] = {-4.8 - drift_m * (1.0 - before_s), end_y_m + speed_mps * before_s};
      h.heading_rad[k] = -1.5707963267948966;
      h.speed_mps[k] = speed_mps;
      h.valid[k] = true;
    }
    return h;
  }
  static double deviation(const AgentHistory& h) { return history_road_graph_deviation_m(*generator_, h); }

  static test::ScratchDir* dir_;
  static SumoNet* net_;
  static IntentGenerator* generator_;
};
test::ScratchDir* Adaptive::dir_ = nullptr;
SumoNet* Adaptive::net_ = nullptr;
IntentGenerator* Adaptive::generator_ = nullptr;

TEST_F(Adaptive, ALaneFollowerConformsADrifterASpeederAndAPedestrianDoNot) {
  EXPECT_LT(deviation(southbound(10.0)), 0.3);
  // 3 m west of its lane by t, still within the association's 5 m: off the graph by about 3 m.
  const double drifted = deviation(southbound(10.0, 3.0));
  EXPECT_GT(drifted, 2.5);
  EXPECT_LT(drifted, 3.5);
  // 40 m/s on a 13.9 m/s street: one second covers more than limit + 15 mph reach.
  EXPECT_GT(deviation(southbound(40.0, 0.0, AgentClass::vehicle, 120.0)), 15.0);
  EXPECT_TRUE(std::isinf(deviation(southbound(1.2, 0.0, AgentClass::pedestrian))));
  // No lane within 5 m at t: no association, no conformity.
  EXPECT_TRUE(std::isinf(deviation(southbound(10.0, 8.0))));
  const ConformityParams loose{.max_deviation_m = 5.0}, tight{.max_deviation_m = 1.0};
  EXPECT_TRUE(conforms_to_road_graph(*generator_, southbound(10.0, 3.0), loose));
  EXPECT_FALSE(conforms_to_road_graph(*generator_, southbound(10.0, 3.0), tight));
  EXPECT_FALSE(conforms_to_road_graph(*generator_, southbound(1.2, 0.0, AgentClass::pedestrian), {.max_deviation_m = INFINITY}));
}

TEST_F(Adaptive, EachTargetIsAnsweredByItsPredictorAsIfAlone) {
  Scene scene;
  scene.agents = {southbound(10.0), southbound(10.0, 3.0), southbound(1.2, 0.0, AgentClass::pedestrian)};
  scene.agents[2].xy.fill({-12.0, 120.0});  // on the sidewalk side, out of the vehicles' way
  scene.targets = {2, 0, 1};
  const auto adaptive = make_predictor("intent-kinematic", *generator_, IntentMode::adaptive);
  const std::vector<TargetPrediction> out = adaptive->predict(scene);
  ASSERT_EQ(out.size(), 3u);
  const auto dynamic = make_intent_kinematic(*generator_, IntentMode::dynamic);
  const auto mixed = make_intent_kinematic(*generator_, IntentMode::mixed);
  const Predictor* expected_by[] = {mixed.get(), dynamic.get(), mixed.get()};
  const IntentMode used[] = {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed};
  const FallbackReason why[] = {FallbackReason::not_vehicle, FallbackReason::none, FallbackReason::history_off_road_graph};
  for (std::size_t j = 0; j < 3; ++j) {
    EXPECT_EQ(out[j].agent, scene.targets[j]);
    ASSERT_TRUE(out[j].intents) << j;
    EXPECT_EQ(out[j].intents->mode_requested, IntentMode::adaptive) << j;
    EXPECT_EQ(out[j].intents->mode_used, used[j]) << j;
    EXPECT_EQ(out[j].intents->fallback, why[j]) << j;
    const TargetPrediction alone = predict_alone(*expected_by[j], scene.agents[scene.targets[j]]);
    ASSERT_EQ(out[j].modes.size(), alone.modes.size()) << j;
    for (std::size_t m = 0; m < alone.modes.size(); ++m) {
      EXPECT_EQ(out[j].modes[m].xy, alone.modes[m].xy) << j;
      EXPECT_EQ(out[j].modes[m].score, alone.modes[m].score) << j;
    }
  }
  EXPECT_THROW(generator_->generate(scene.agents[0].current_pose(), IntentMode::adaptive), std::invalid_argument);
}

TEST_F(Adaptive, ABundleNamesTwoModelsAndATolerance) {
  // Copies of two shipped models, so that one can be replaced below.
  const std::filesystem::path shipped = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "results/models", models = dir_->path() / "m";
  for (const char* m : {"dynamic", "mixed"}) {
    std::filesystem::create_directories(models / m);
    std::filesystem::copy_file(shipped / m / kModelFileName, models / m / kModelFileName, std::filesystem::copy_options::overwrite_existing);
  }
  const std::filesystem::path folder = dir_->path() / "bundle";
  const AdaptiveBundle written{models / "dynamic", models / "mixed", {.max_deviation_m = 1.5}};
  save_adaptive_bundle(written, folder, "a test");
  ASSERT_TRUE(is_adaptive_bundle(folder.string()));
  const AdaptiveBundle read = load_adaptive_bundle(folder);
  EXPECT_EQ(read.conforming, (models / "dynamic").lexically_normal());
  EXPECT_EQ(read.otherwise, (models / "mixed").lexically_normal());
  EXPECT_DOUBLE_EQ(read.conformity.max_deviation_m, 1.5);
  check_predictor_name(folder.string());
  EXPECT_TRUE(uses_intention_points(folder.string()));
  // A bundle runs adaptive only; one model never does.
  EXPECT_NO_THROW(check_predictor_intents(folder.string(), IntentMode::adaptive));
  EXPECT_THROW(check_predictor_intents(folder.string(), IntentMode::mixed), std::invalid_argument);
  EXPECT_THROW(check_predictor_intents((models / "mixed").string(), IntentMode::adaptive), std::invalid_argument);
  EXPECT_NO_THROW(check_predictor_intents("intent-kinematic", IntentMode::adaptive));

  const std::string good = test::read_bytes(folder / kAdaptiveFileName);
  auto refused = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    const std::size_t at = text.find(from);
    if (at == std::string::npos) return std::string("no '" + from + "' in the bundle");
    text.replace(at, from.size(), to);
    test::write_text(folder, kAdaptiveFileName, text);
    try {
      load_adaptive_bundle(folder);
      return std::string("accepted");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
  };
  EXPECT_NE(refused("max_deviation_m: 1.5", "max_deviation_m: -1").find("max_deviation_m"), std::string::npos);
  EXPECT_NE(refused("max_deviation_m: 1.5", "max_deviation_m: wide").find("max_deviation_m"), std::string::npos);
  EXPECT_NE(refused("history_s:", "histroy_s:").find("histroy_s"), std::string::npos);
  const std::string missing = refused("/mixed", "/nothing");
  EXPECT_NE(missing.find("otherwise"), std::string::npos) << missing;
  EXPECT_NE(missing.find("nothing"), std::string::npos) << missing;
  EXPECT_NE(refused("intentloop-adaptive-1", "intentloop-adaptive-9").find("format"), std::string::npos);
  EXPECT_EQ(refused("max_deviation_m: 1.5", "max_deviation_m: .inf"), "accepted");
  EXPECT_NE(refused("conforming_hash: \"", "conforming_hash: \"0").find("refit"), std::string::npos);
  // A model retrained since the fit: the bundle is refused, naming the model.
  test::write_text(folder, kAdaptiveFileName, good);
  std::filesystem::copy_file(models / "mixed" / kModelFileName, models / "dynamic" / kModelFileName,
                             std::filesystem::copy_options::overwrite_existing);
  try {
    load_adaptive_bundle(folder);
    ADD_FAILURE() << "a bundle with other weights was accepted";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("conforming"), std::string::npos) << what;
    EXPECT_NE(what.find("refit"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace intentloop
