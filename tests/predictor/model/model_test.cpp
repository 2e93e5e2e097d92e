// The MTR-style model (predictor/model) on a real recording: inputs and output
// shapes, overfitting, save and load, determinism, resume, the three intent
// modes through one model, NMS, and bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <utility>

#include <nlohmann/json.hpp>

#include "bridge/sumo/process.hpp"
#include "predictor/model/mtr.hpp"
#include "sim/record/record.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/eval/train.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

// One short grid_small recording shared by the suite (a few seconds of SUMO).
class Model : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::ScratchDir("model");
    RecordOptions options;
    options.cache_dir = *dir_ / "cache";
    options.progress = false;
    record_dataset(load_scenario(std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml"), options, dataset());
    nets_ = new DatasetNets(default_static_intents());
    scenes_ = new std::vector<TrainingScene>(training_scenes(dataset(), *nets_));
  }
  static void TearDownTestSuite() {
    delete scenes_;
    delete nets_;
    delete dir_;
  }
  static std::filesystem::path dataset() { return *dir_ / "grid_small.h5"; }
  static const std::vector<TrainingScene>& scenes() { return *scenes_; }
  // The scene with the most targets.
  static const TrainingScene& busiest() {
    const TrainingScene* best = &scenes_->front();
    for (const TrainingScene& s : *scenes_) best = s.scene.targets.size() > best->scene.targets.size() ? &s : best;
    return *best;
  }
  static MtrConfig tiny() { return load_mtr_config(std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/tiny.yaml"); }
  static TrainOptions options(const MtrConfig& config, const std::filesystem::path& out) {
    TrainOptions o;
    o.config = config;
    o.intents = IntentMode::dynamic;
    o.out_dir = out;
    o.threads = 1;
    o.progress = false;
    return o;
  }
  static std::vector<nlohmann::json> log_of(const std::filesystem::path& out) {
    std::vector<nlohmann::json> lines;
    std::ifstream in(out / "train_log.jsonl");
    for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
    return lines;
  }
  static test::ScratchDir* dir_;
  static DatasetNets* nets_;
  static std::vector<TrainingScene>* scenes_;
};
test::ScratchDir* Model::dir_ = nullptr;
DatasetNets* Model::nets_ = nullptr;
std::vector<TrainingScene>* Model::scenes_ = nullptr;

bool same_predictions(const std::vector<TargetPrediction>& a, const std::vector<TargetPrediction>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t t = 0; t < a.size(); ++t) {
    if (a[t].modes.size() != b[t].modes.size()) return false;
    for (std::size_t m = 0; m < a[t].modes.size(); ++m) {
      if (a[t].modes[m].score != b[t].modes[m].score) return false;
      for (std::size_t k = 0; k < kFutureSteps; ++k) {
        if (a[t].modes[m].xy[k] != b[t].modes[m].xy[k]) return false;
      }
    }
  }
  return true;
}

TEST_F(Model, InputsHoldEveryTokenAndEachTargetsContext) {
  const TrainingScene& ts = busiest();
  const MtrConfig c = tiny();
  const MapPolylines map(ts.generator->graph(), c.model);
  ASSERT_GT(map.size(), 50u);
  std::vector<const Eigen::Matrix2Xd*> points;
  std::vector<Intents> intents;
  for (std::size_t t : ts.scene.targets) intents.push_back(ts.generator->generate(ts.scene.agents[t].current_pose(), IntentMode::dynamic));
  for (const Intents& i : intents) points.push_back(&i.points);
  const SceneInputs in = build_scene_inputs(map, ts.scene, ts.scene.targets, points, c.model, false, &ts.futures);
  EXPECT_EQ(in.targets, static_cast<int>(ts.scene.targets.size()));
  EXPECT_EQ(in.queries, 64);
  EXPECT_GT(in.polylines, 0);
  EXPECT_EQ(in.agent_points.size(), static_cast<std::size_t>(in.agents) * kHistorySteps * kAgentFeatures);
  EXPECT_EQ(in.token_neighbours.size(), static_cast<std::size_t>(in.tokens() * c.model.encoder_neighbours));
  for (std::int64_t t = 0; t < in.tokens(); ++t) EXPECT_EQ(in.token_neighbours[t * in.neighbours], t) << "a token attends to itself first";
  // A target is its own nearest context agent, and its label starts where it stands.
  for (int t = 0; t < in.targets; ++t) {
    EXPECT_EQ(in.target_context_agents[t * in.target_agents], in.target_token[t]);
    if (in.target_future_valid[t * kFutureSteps]) {
      EXPECT_LT(std::hypot(in.target_future[t * kFutureSteps * 4], in.target_future[t * kFutureSteps * 4 + 1]), 3.0);
    }
  }
}

TEST_F(Model, PredictsSixModesOfEightSecondsWithProbabilities) {
  const MtrModel model(tiny(), default_static_intents(), IntentMode::dynamic);
  const TrainingScene& ts = busiest();
  const auto predictor = model.predictor(*ts.generator, IntentMode::dynamic);
  const std::vector<TargetPrediction> out = predictor->predict(ts.scene);
  ASSERT_EQ(out.size(), ts.scene.targets.size());
  for (std::size_t t = 0; t < out.size(); ++t) {
    EXPECT_EQ(out[t].agent, ts.scene.targets[t]);
    ASSERT_EQ(out[t].modes.size(), 6u);
    double total = 0;
    for (const Trajectory& m : out[t].modes) {
      total += m.score;
      for (const auto& p : m.xy) ASSERT_TRUE(p.allFinite());
    }
    EXPECT_NEAR(total, 1.0, 1e-9);
    ASSERT_TRUE(out[t].intents.has_value());
    EXPECT_EQ(out[t].intents->points.cols(), 64);
  }
}

TEST_F(Model, OneModelRunsAllThreeIntentModes) {
  const MtrModel model(tiny(), default_static_intents(), IntentMode::mixed);
  const TrainingScene& ts = busiest();
  std::vector<std::vector<TargetPrediction>> outs;
  for (IntentMode m : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed}) {
    outs.push_back(model.predictor(*ts.generator, m)->predict(ts.scene));
    for (const TargetPrediction& p : outs.back()) EXPECT_EQ(p.intents->mode_requested, m);
  }
  // Some vehicle is associated with a lane, so its dynamic points, and the paths through them, differ.
  EXPECT_FALSE(same_predictions(outs[0], outs[1]));
}

TEST_F(Model, SaveThenLoadPredictsTheSame) {
  test::ScratchDir out("model_save");
  const MtrModel model(tiny(), default_static_intents(), IntentMode::dynamic);
  model.save(out / "m.pt");
  const MtrModel loaded = MtrModel::load(out / "m.pt");
  EXPECT_EQ(loaded.trained_mode(), IntentMode::dynamic);
  EXPECT_EQ(loaded.parameter_count(), model.parameter_count());
  const TrainingScene& ts = busiest();
  EXPECT_TRUE(same_predictions(model.predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene),
                               loaded.predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene)));
}

TEST_F(Model, ThreadsDoNotChangeAPrediction) {
  // The threads split the intention points and the decoder's chunks; each
  // chunk runs on one torch thread, so the bytes must not change.
  const MtrModel model(tiny(), default_static_intents(), IntentMode::mixed);
  const TrainingScene& ts = busiest();
  ASSERT_GE(ts.scene.targets.size(), 40u);  // several chunks
  const auto one = model.predictor(*ts.generator, IntentMode::mixed, 1)->predict(ts.scene);
  EXPECT_TRUE(same_predictions(one, model.predictor(*ts.generator, IntentMode::mixed, 2)->predict(ts.scene)));
  EXPECT_TRUE(same_predictions(one, model.predictor(*ts.generator, IntentMode::mixed, 3)->predict(ts.scene)));
}

// The largest differences between two predictions of the same targets: in score, and in position (m).
std::pair<double, double> worst_differences(const std::vector<TargetPrediction>& a, const std::vector<TargetPrediction>& b) {
  double score = 0, xy = 0;
  for (std::size_t t = 0; t < a.size(); ++t) {
    for (std::size_t m = 0; m < a[t].modes.size(); ++m) {
      score = std::max(score, std::abs(a[t].modes[m].score - b[t].modes[m].score));
      for (std::size_t k = 0; k < kFutureSteps; ++k) xy = std::max(xy, (a[t].modes[m].xy[k] - b[t].modes[m].xy[k]).norm());
    }
  }
  return {score, xy};
}

TEST_F(Model, WithTheSceneAsContextATargetsAnswerDoesNotDependOnItsCoTargets) {
  // Adaptive intents split a scene's targets over two models; the model crops
  // the scene around its targets, so without the context the answers change.
  // With it only float rounding remains (the decoder's batches are smaller).
  const MtrModel model(tiny(), default_static_intents(), IntentMode::mixed);
  const TrainingScene& ts = busiest();
  const auto predictor = model.predictor(*ts.generator, IntentMode::mixed, 1);
  const auto all = predictor->predict(ts.scene);
  // The two targets farthest apart, alone: the crop around them leaves most of the scene out.
  std::size_t first = 0, second = 1;
  auto at = [&](std::size_t j) { return ts.scene.agents[ts.scene.targets[j]].xy.back(); };
  for (std::size_t i = 0; i < all.size(); ++i) {
    for (std::size_t j = i + 1; j < all.size(); ++j) {
      if ((at(i) - at(j)).norm() > (at(first) - at(second)).norm()) first = i, second = j;
    }
  }
  Scene two = ts.scene;
  two.targets = {ts.scene.targets[first], ts.scene.targets[second]};
  const std::vector<TargetPrediction> expected = {all[first], all[second]};
  const auto [score_cropped, xy_cropped] = worst_differences(expected, predictor->predict(two));
  two.context = ts.scene.targets;
  const auto [score, xy] = worst_differences(expected, predictor->predict(two));
  EXPECT_GT(xy_cropped, 1e-3) << "the crop did not change: the test shows nothing";
  EXPECT_LT(score, 1e-6) << "cropped: " << score_cropped;
  EXPECT_LT(xy, 1e-4) << "cropped: " << xy_cropped;
}

TEST_F(Model, ASmallModelOverfitsOneSceneOf32Targets) {
  // The default model's widths (the tiny config's 16 channels cannot memorise
  // every agent's 8 s future for the dense loss), one layer each.
  MtrConfig c = load_mtr_config(std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/default.yaml");
  c.model.encoder_layers = 1;
  c.model.decoder_layers = 1;
  c.train.epochs = 1;
  c.train.targets_per_step = 32;
  c.train.learning_rate = 2e-3;
  ASSERT_GE(busiest().scene.targets.size(), 32u);
  // One epoch of 400 steps on the same scene; a cluster of 32 targets is drawn each step.
  TrainingScene one = busiest();
  one.scene.targets.resize(32);
  const std::vector<TrainingScene> copies(400, one);
  test::ScratchDir out("model_overfit");
  const TrainSummary s = train_mtr(copies, MtrModel(c, default_static_intents(), IntentMode::dynamic), options(c, out.path()));
  EXPECT_LE(s.last_step_loss, 0.1 * s.first_step_loss) << "first " << s.first_step_loss << ", last " << s.last_step_loss;
}

TEST_F(Model, SameSeedOneThreadTrainsTheSameAndResumeMatchesAnUnbrokenRun) {
  MtrConfig c = tiny();
  c.train.epochs = 3;
  c.train.scene_stride = 4;
  test::ScratchDir a("model_a"), b("model_b");
  train_mtr(scenes(), MtrModel(c, default_static_intents(), IntentMode::dynamic), options(c, a.path()));
  // b stops after one epoch, as a killed run would (its checkpoint is from then), and resumes.
  MtrConfig first = c;
  first.train.epochs = 1;
  train_mtr(scenes(), MtrModel(first, default_static_intents(), IntentMode::dynamic), options(first, b.path()));
  const TrainSummary resumed = train_mtr(scenes(), MtrModel(c, default_static_intents(), IntentMode::dynamic), options(c, b.path()));
  EXPECT_TRUE(resumed.resumed);
  EXPECT_EQ(resumed.epochs_done, 3);
  const TrainingScene& ts = busiest();
  const auto pa = MtrModel::load(a / "last.pt").predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  const auto pb = MtrModel::load(b / "last.pt").predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  EXPECT_TRUE(same_predictions(pa, pb));
  EXPECT_EQ(log_of(a.path()).back()["loss"], log_of(b.path()).back()["loss"]);
}

// With two threads, two replicas split each step's targets and sum their
// gradients: the same step as one replica up to rounding, and the same run
// every time.
TEST_F(Model, TwoReplicasTrainAsOneUpToRoundingAndTheSameEachTime) {
  MtrConfig one_step = tiny();
  one_step.train.epochs = 1;
  one_step.train.scene_stride = static_cast<int>(scenes().size());  // one scene: one step
  test::ScratchDir single("replica_1"), split("replica_2");
  TrainOptions o1 = options(one_step, single.path()), o2 = options(one_step, split.path());
  o2.threads = 2;
  const TrainSummary s1 = train_mtr(scenes(), MtrModel(one_step, default_static_intents(), IntentMode::dynamic), o1);
  const TrainSummary s2 = train_mtr(scenes(), MtrModel(one_step, default_static_intents(), IntentMode::dynamic), o2);
  EXPECT_NEAR(s2.first_step_loss, s1.first_step_loss, 1e-5 * std::abs(s1.first_step_loss));
  const TrainingScene& ts = busiest();
  const auto p1 = MtrModel::load(single / "last.pt").predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  const auto p2 = MtrModel::load(split / "last.pt").predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  ASSERT_EQ(p1.size(), p2.size());
  double largest_m = 0.0;
  for (std::size_t t = 0; t < p1.size(); ++t) {
    ASSERT_EQ(p1[t].modes.size(), p2[t].modes.size());
    for (std::size_t m = 0; m < p1[t].modes.size(); ++m) largest_m = std::max(largest_m, (p1[t].modes[m].xy.back() - p2[t].modes[m].xy.back()).norm());
  }
  EXPECT_LT(largest_m, 0.01) << "endpoints after one step, one replica against two";

  MtrConfig c = tiny();
  c.train.scene_stride = 4;
  test::ScratchDir a("replica_a"), b("replica_b");
  TrainOptions oa = options(c, a.path()), ob = options(c, b.path());
  oa.threads = ob.threads = 2;
  train_mtr(scenes(), MtrModel(c, default_static_intents(), IntentMode::dynamic), oa);
  train_mtr(scenes(), MtrModel(c, default_static_intents(), IntentMode::dynamic), ob);
  const auto pa = MtrModel::load(a / "last.pt").predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  const auto pb = MtrModel::load(b / "last.pt").predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  EXPECT_TRUE(same_predictions(pa, pb));
  EXPECT_EQ(log_of(a.path()).back()["loss"], log_of(b.path()).back()["loss"]);
}

TEST(ModelNms, KeepsTheBestAndSkipsNeighboursWithin2_5m) {
  const std::vector<Eigen::Vector2d> ends = {{0, 0}, {1, 0}, {10, 0}, {10, 2}, {20, 0}, {30, 0}, {40, 0}, {50, 0}};
  const std::vector<double> scores = {0.30, 0.25, 0.15, 0.10, 0.08, 0.06, 0.04, 0.02};
  EXPECT_EQ(nms_select(ends, scores, 6, 2.5), (std::vector<int>{0, 2, 4, 5, 6, 7}));
  // Too few apart: the best suppressed ones fill up, in score order.
  EXPECT_EQ(nms_select({{0, 0}, {1, 0}, {2, 0}}, {0.2, 0.5, 0.3}, 3, 2.5), (std::vector<int>{1, 2, 0}));
  EXPECT_EQ(nms_select(ends, scores, 3, 0.0), (std::vector<int>{0, 1, 2}));
}

TEST(ModelErrors, ABadFileOrConfigIsNamed) {
  test::ScratchDir dir("model_errors");
  const auto junk = test::write_text(dir.path(), "junk.pt", "not a model");
  try {
    MtrModel::load(junk);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("junk.pt"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(is_model_path((dir / "missing").string()));
  const auto bad = test::write_text(dir.path(), "bad.yaml", "name: x\nmodel:\n  d_model: 64\n  layers: 3\n");
  try {
    load_mtr_config(bad);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml:4"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("model.layers"), std::string::npos) << e.what();
  }
  const auto odd = test::write_text(dir.path(), "odd.yaml", "model:\n  d_model: 30\n  heads: 4\n");
  EXPECT_THROW(load_mtr_config(odd), std::runtime_error);
}

}  // namespace
}  // namespace intentloop

namespace intentloop {
namespace {

ProcessOptions unchecked() {
  ProcessOptions o;
  o.check = false;
  return o;
}

TEST_F(Model, TrainAndEvalFromTheCommandLine) {
  test::ScratchDir out("model_cli");
  const std::string config = std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/tiny.yaml";
  const std::vector<std::string> train = {INTENTLOOP_CLI, "train", "--config", config, "--intents", "dynamic", "--train", dataset().string(),
                                          "--val", dataset().string(), "--static", "builtin", "-q", "-o", (out / "m").string()};
  const ProcessResult t = run_process(train, unchecked());
  ASSERT_EQ(t.exit_code, 0) << t.stderr_text;
  EXPECT_TRUE(std::filesystem::exists(out / "m" / "model.pt"));
  const auto log = log_of(out / "m");
  ASSERT_EQ(log.size(), 2u);  // the tiny config's epochs
  EXPECT_GT(log.back()["validation"][0]["overall"]["objects"].get<int>(), 0);
  // Run again: nothing left to do, and it says it resumed.
  const ProcessResult again = run_process(train, unchecked());
  EXPECT_EQ(again.exit_code, 0);
  EXPECT_NE(again.stdout_text.find("resumed"), std::string::npos) << again.stdout_text;

  const ProcessResult e = run_process({INTENTLOOP_CLI, "eval", dataset().string(), "--predictor", (out / "m").string(), "--intents", "dynamic",
                                       "--static", "builtin", "-q", "--no-plots", "-o", (out / "eval").string()},
                                      unchecked());
  ASSERT_EQ(e.exit_code, 0) << e.stderr_text;
  std::ifstream in(out / "eval" / "metrics.json");
  const auto metrics = nlohmann::json::parse(in);
  EXPECT_EQ(metrics["intents"], "dynamic");
  EXPECT_GT(metrics["samples"].get<int>(), 0);
  EXPECT_TRUE(metrics["classes"]["vehicle"]["8s"]["ci95"]["min_fde_m"].is_array());

  const ProcessResult bad = run_process({INTENTLOOP_CLI, "eval", dataset().string(), "--predictor", (out / "nothing").string(), "-o",
                                         (out / "bad").string()},
                                        unchecked());
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.stderr_text.find("nothing"), std::string::npos) << bad.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(out / "bad" / "metrics.json"));
}

TEST_F(Model, CalibrateFitsATemperaturePerClassThatTheCalibratedModelPredictsWith) {
  test::ScratchDir out("model_calibrate");
  const MtrModel model(tiny(), default_static_intents(), IntentMode::dynamic);
  std::filesystem::create_directories(out / "m");
  model.save(out / "m" / "model.pt");
  auto calibrate = [&](const std::filesystem::path& from, const std::filesystem::path& to) {
    return run_process({INTENTLOOP_CLI, "calibrate", from.string(), "--val", dataset().string(), "--static", "builtin", "-q", "-o", to.string()},
                       unchecked());
  };
  const ProcessResult c = calibrate(out / "m", out / "cal");
  ASSERT_EQ(c.exit_code, 0) << c.stderr_text;
  std::ifstream in(out / "cal" / "calibration.json");
  const auto report = nlohmann::json::parse(in);
  EXPECT_EQ(report["intents"], "dynamic");  // the mode the model was trained in
  const MtrModel calibrated = MtrModel::load(out / "cal");
  const auto& temperature = calibrated.config().model.score_temperature;
  bool any_fitted = false;
  for (const AgentClass k : kAgentClasses) {
    const auto& f = report["classes"][std::string(to_string(k))];
    EXPECT_DOUBLE_EQ(f["temperature"].get<double>(), temperature[static_cast<std::size_t>(k)]) << to_string(k);
    if (!f["fitted"].get<bool>()) continue;
    any_fitted = true;
    EXPECT_LE(f["log_loss_after"].get<double>(), f["log_loss_before"].get<double>() + 1e-12) << to_string(k);
  }
  ASSERT_TRUE(any_fitted) << report.dump(2);
  // The same paths in the same order; each target's scores tempered by its class's temperature.
  const TrainingScene& ts = busiest();
  const auto before = model.predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  const auto after = calibrated.predictor(*ts.generator, IntentMode::dynamic)->predict(ts.scene);
  ASSERT_EQ(before.size(), after.size());
  for (std::size_t t = 0; t < before.size(); ++t) {
    std::vector<Trajectory> expected = before[t].modes;
    temper_scores(expected, temperature[static_cast<std::size_t>(ts.scene.agents[before[t].agent].agent_class)]);
    ASSERT_EQ(after[t].modes.size(), expected.size());
    for (std::size_t m = 0; m < expected.size(); ++m) {
      EXPECT_NEAR(after[t].modes[m].score, expected[m].score, 1e-12);
      EXPECT_EQ(after[t].modes[m].xy.back(), before[t].modes[m].xy.back());
    }
  }
  // Calibrated again on the same data: nothing left to fit, the temperatures compose to about the same.
  ASSERT_EQ(calibrate(out / "cal", out / "cal2").exit_code, 0);
  const auto again = MtrModel::load(out / "cal2").config().model.score_temperature;  // a copy: the model is a temporary
  for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(again[k] / temperature[k], 1.0, 0.01) << k;

  const ProcessResult bad = calibrate(out / "nothing", out / "bad");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.stderr_text.find("nothing"), std::string::npos) << bad.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(out / "bad"));
}

TEST_F(Model, TrainingStopsWhenValidationStopsImprovingAndTakesItsSeedFromTheCommandLine) {
  // Issue 33's campaigns: a learning rate too small to change the validation
  // mAP, so epoch 1 stays the best and patience 2 stops the run after epoch 3
  // of 12; the seed given on the command line is the one the model records.
  test::ScratchDir out("model_patience");
  std::string text = test::read_bytes(std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/configs/tiny.yaml");
  text.replace(text.find("  epochs: 2"), 11, "  epochs: 12\n  patience: 2");
  text.replace(text.find("  learning_rate: 0.002"), 22, "  learning_rate: 1.0e-20");
  const auto config = test::write_text(out.path(), "patient.yaml", text);
  const ProcessResult t = run_process({INTENTLOOP_CLI, "train", "--config", config.string(), "--intents", "static", "--train",
                                       dataset().string(), "--val", dataset().string(), "--static", "builtin", "--seed", "7", "-q",
                                       "-o", (out / "m").string()},
                                      unchecked());
  ASSERT_EQ(t.exit_code, 0) << t.stderr_text;
  EXPECT_EQ(log_of(out / "m").size(), 3u) << t.stderr_text;
  EXPECT_NE(t.stderr_text.find("without a better validation mAP"), std::string::npos) << t.stderr_text;
  const std::string saved = test::read_bytes(out / "m" / "config.yaml");
  EXPECT_NE(saved.find("seed: 7\n"), std::string::npos) << saved;
  EXPECT_NE(saved.find("patience: 2\n"), std::string::npos) << saved;
}

TEST_F(Model, FitAdaptiveChoosesTheBestToleranceAndEvalRunsTheBundleAsFitted) {
  test::ScratchDir out("model_adaptive");
  MtrConfig other = tiny();
  other.train.seed += 1;  // other weights: the two answers differ
  std::filesystem::create_directories(out / "dyn");
  std::filesystem::create_directories(out / "mix");
  MtrModel(tiny(), default_static_intents(), IntentMode::dynamic).save(out / "dyn" / "model.pt");
  MtrModel(other, default_static_intents(), IntentMode::mixed).save(out / "mix" / "model.pt");
  const ProcessResult f = run_process({INTENTLOOP_CLI, "fit-adaptive", "--dynamic", (out / "dyn").string(), "--otherwise",
                                       (out / "mix").string(), "--val", dataset().string(), "--static", "builtin", "-q", "-o",
                                       (out / "bundle").string()},
                                      unchecked());
  ASSERT_EQ(f.exit_code, 0) << f.stderr_text;
  std::ifstream in(out / "bundle" / "fit.json");
  const auto fit = nlohmann::json::parse(in);
  const auto& rows = fit["rows"];
  ASSERT_EQ(rows.size(), 10u);
  std::size_t best = 0;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    if (rows[r]["mean_map"].get<double>() > rows[best]["mean_map"].get<double>()) best = r;
    // A looser tolerance sends at least as many vehicles to the dynamic model.
    if (r > 0) {
      EXPECT_GE(rows[r]["conforming_share"].get<double>(), rows[r - 1]["conforming_share"].get<double>());
    }
  }
  EXPECT_EQ(fit["chosen"], rows[best]);
  EXPECT_GT(rows.back()["conforming_share"].get<double>(), 0.5);  // most of grid_small's vehicles follow their lanes
  EXPECT_LT(rows.front()["conforming_share"].get<double>(), rows.back()["conforming_share"].get<double>());

  const ProcessResult e = run_process({INTENTLOOP_CLI, "eval", dataset().string(), "--predictor", (out / "bundle").string(), "--static",
                                       "builtin", "--no-plots", "-q", "--bootstrap", "0", "-o", (out / "eval").string()},
                                      unchecked());
  ASSERT_EQ(e.exit_code, 0) << e.stderr_text;
  std::ifstream m(out / "eval" / "metrics.json");
  const auto metrics = nlohmann::json::parse(m);
  EXPECT_EQ(metrics["intents"], "adaptive");
  EXPECT_NEAR(metrics["overall"]["map"].get<double>(), fit["chosen"]["mean_map"].get<double>(), 1e-6);
  // The share the fit counted is the share of vehicle rows the dynamic model answered.
  std::ifstream csv(out / "eval" / "samples.csv");
  std::string line;
  std::getline(csv, line);
  double vehicles = 0, dynamic = 0;
  while (std::getline(csv, line)) {
    std::vector<std::string> cells;
    std::stringstream row(line);
    for (std::string c; std::getline(row, c, ',');) cells.push_back(c);
    if (cells.at(2) != "vehicle") continue;
    ++vehicles;
    dynamic += cells.at(7) == "dynamic";
  }
  EXPECT_NEAR(dynamic / vehicles, fit["chosen"]["conforming_share"].get<double>(), 1e-12);

  for (const auto& [predictor, intents] : {std::pair{out / "bundle", "mixed"}, std::pair{out / "dyn", "adaptive"}}) {
    const ProcessResult bad = run_process({INTENTLOOP_CLI, "eval", dataset().string(), "--predictor", predictor.string(), "--intents", intents,
                                           "--no-plots", "-q", "-o", (out / "bad").string()},
                                          unchecked());
    EXPECT_NE(bad.exit_code, 0);
    EXPECT_NE(bad.stderr_text.find("adaptive bundle"), std::string::npos) << bad.stderr_text;
    EXPECT_FALSE(std::filesystem::exists(out / "bad"));
  }
}

}  // namespace
}  // namespace intentloop
