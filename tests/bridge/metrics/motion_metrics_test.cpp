// WOMD metrics on hand-computed fixtures.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include <Eigen/Geometry>

#include "bridge/metrics/motion_metrics.hpp"

namespace intentloop {
namespace {

// An object moving along +x at `speed` from the origin, ground truth valid everywhere.
ObjectPrediction straight_object(double speed, AgentClass c = AgentClass::vehicle) {
  ObjectPrediction o;
  o.agent_class = c;
  o.current = {{0, 0}, 0.0, {speed, 0}, true};
  for (int i = 0; i < 80; ++i) o.future[static_cast<std::size_t>(i)] = {{speed * 0.1 * (i + 1), 0}, 0.0, {speed, 0}, true};
  return o;
}

// A prediction equal to the ground truth plus a constant offset.
PredictedTrajectory offset_prediction(const ObjectPrediction& o, Eigen::Vector2d offset, double score) {
  PredictedTrajectory p;
  for (int s = 0; s < kPredictionSteps; ++s) p.xy[static_cast<std::size_t>(s)] = o.future[static_cast<std::size_t>(future_index_of(s))].xy + offset;
  p.score = score;
  return p;
}

TEST(MotionMetrics, HorizonsAreTheChallengeSteps) {
  EXPECT_EQ(kHorizons[0].future_index(), 29);
  EXPECT_EQ(kHorizons[1].future_index(), 49);
  EXPECT_EQ(kHorizons[2].future_index(), 79);
}

TEST(MotionMetrics, SpeedScaleRegimes) {
  EXPECT_DOUBLE_EQ(speed_scale(0.0), 0.5);
  EXPECT_DOUBLE_EQ(speed_scale(1.39), 0.5);
  EXPECT_DOUBLE_EQ(speed_scale(6.2), 0.75);
  EXPECT_DOUBLE_EQ(speed_scale(11.0), 1.0);
  EXPECT_DOUBLE_EQ(speed_scale(30.0), 1.0);
}

TEST(MotionMetrics, MissJustInsideAndJustOutsideEveryThreshold) {
  for (double speed : {1.0, 6.2, 20.0}) {
    const double scale = speed_scale(speed);
    for (const Horizon& h : kHorizons) {
      // Ground truth heading 90 degrees: longitudinal is +y, lateral is -x.
      const GtState gt{{10, 20}, std::numbers::pi / 2, {0, speed}, true};
      const double lat = h.lateral_threshold_m * scale, lon = h.longitudinal_threshold_m * scale;
      EXPECT_TRUE(is_match({10 - lat + 1e-6, 20}, gt, h.lateral_threshold_m, h.longitudinal_threshold_m, scale));
      EXPECT_FALSE(is_match({10 - lat - 1e-6, 20}, gt, h.lateral_threshold_m, h.longitudinal_threshold_m, scale));
      EXPECT_TRUE(is_match({10, 20 + lon - 1e-6}, gt, h.lateral_threshold_m, h.longitudinal_threshold_m, scale));
      EXPECT_FALSE(is_match({10, 20 + lon + 1e-6}, gt, h.lateral_threshold_m, h.longitudinal_threshold_m, scale));
      // Through the whole evaluation: a single prediction offset laterally.
      ObjectPrediction inside = straight_object(speed), outside = straight_object(speed);
      inside.predictions = {offset_prediction(inside, {0, lat - 1e-6}, 1.0)};
      outside.predictions = {offset_prediction(outside, {0, lat + 1e-6}, 1.0)};
      const std::size_t hi = static_cast<std::size_t>(&h - kHorizons.data());
      EXPECT_EQ(evaluate_motion({inside}).cells[0][hi].miss_rate, 0.0) << speed << " " << h.seconds;
      EXPECT_EQ(evaluate_motion({outside}).cells[0][hi].miss_rate, 1.0) << speed << " " << h.seconds;
    }
  }
}

TEST(MotionMetrics, MinAdeAndMinFdeByHand) {
  ObjectPrediction o = straight_object(10.0);
  o.predictions = {offset_prediction(o, {0, 3.0}, 0.2), offset_prediction(o, {0, 1.0}, 0.8)};
  // Invalid ground truth at 2 Hz step 1 (10 Hz index 9) is skipped by minADE.
  o.future[9].valid = false;
  o.predictions[1].xy[0] += Eigen::Vector2d(0, 2.0);  // step 0 of the better mode is off by 3 m
  const MotionMetrics m = evaluate_motion({o});
  // 3 s: steps 0..5, step 1 invalid: mode 1 has errors 3,1,1,1,1 -> 7/5; mode 0 has 3 everywhere.
  EXPECT_NEAR(m.cells[0][0].min_ade_m, 7.0 / 5.0, 1e-12);
  EXPECT_NEAR(m.cells[0][0].min_fde_m, 1.0, 1e-12);
  EXPECT_NEAR(m.cells[0][2].min_ade_m, (3.0 + 14.0) / 15.0, 1e-12);
  EXPECT_EQ(m.cells[0][0].ade_count, 1u);
  // No ground truth at the horizon: no minFDE or miss rate for that horizon.
  o.future[79].valid = false;
  const MotionMetrics n = evaluate_motion({o});
  EXPECT_EQ(n.cells[0][2].fde_count, 0u);
  EXPECT_EQ(n.cells[0][2].mr_count, 0u);
  EXPECT_TRUE(std::isnan(n.cells[0][2].miss_rate));
  EXPECT_EQ(n.cells[0][2].ade_count, 1u);
}

// An object whose future goes from the origin (heading +x) to `end` with heading `end_heading`.
ObjectPrediction shaped(Eigen::Vector2d end, double end_heading, double speed) {
  ObjectPrediction o;
  o.current = {{0, 0}, 0.0, {speed, 0}, true};
  for (int i = 0; i < 80; ++i) {
    const double t = (i + 1) / 80.0;
    o.future[static_cast<std::size_t>(i)] = {t * end, t * end_heading, speed * Eigen::Vector2d(std::cos(t * end_heading), std::sin(t * end_heading)), true};
  }
  return o;
}

TEST(MotionMetrics, OneTrajectoryOfEachBucket) {
  struct Case {
    Eigen::Vector2d end;
    double heading;
    double speed;
    TrajectoryBucket expected;
  };
  const double pi = std::numbers::pi;
  const std::vector<Case> cases = {
      {{1.0, 0.5}, 0.0, 0.1, TrajectoryBucket::stationary},
      {{80.0, 1.0}, 0.05, 10.0, TrajectoryBucket::straight},
      {{80.0, 4.0}, 0.1, 10.0, TrajectoryBucket::straight_left},
      {{80.0, -4.0}, -0.1, 10.0, TrajectoryBucket::straight_right},
      {{30.0, 30.0}, pi / 2, 8.0, TrajectoryBucket::left_turn},
      {{30.0, -30.0}, -pi / 2, 8.0, TrajectoryBucket::right_turn},
      {{-5.0, 12.0}, pi, 5.0, TrajectoryBucket::left_u_turn},
      {{-5.0, -12.0}, -pi + 0.01, 5.0, TrajectoryBucket::right_u_turn},
      // Still moving fast but only 2 m: not stationary (speed >= 2 m/s).
      {{2.0, 0.0}, 0.0, 3.0, TrajectoryBucket::straight},
  };
  for (const Case& c : cases) {
    const ObjectPrediction o = shaped(c.end, c.heading, c.speed);
    TrajectoryBucket b{};
    ASSERT_TRUE(classify_trajectory(o.current, o.future, b));
    EXPECT_EQ(b, c.expected) << to_string(c.expected) << " got " << to_string(b);
  }
  // The end state is the last valid one: invalid tail steps are skipped.
  ObjectPrediction turn = shaped({30.0, 30.0}, pi / 2, 8.0);
  for (int i = 40; i < 80; ++i) turn.future[static_cast<std::size_t>(i)].valid = false;
  TrajectoryBucket b{};
  ASSERT_TRUE(classify_trajectory(turn.current, turn.future, b));
  EXPECT_EQ(b, TrajectoryBucket::left_turn);  // halfway: 45 degrees, still a turn
  for (auto& s : turn.future) s.valid = false;
  EXPECT_FALSE(classify_trajectory(turn.current, turn.future, b));
}

TEST(MotionMetrics, MtrBucketRulesDifferWhereTheVersionsDo) {
  struct Case {
    Eigen::Vector2d end;
    double heading;
    double speed;
    TrajectoryBucket rules_2024, rules_mtr;
  };
  const double pi = std::numbers::pi;
  const std::vector<Case> cases = {
      // 4 m while slow: moving in 2024 (< 3 m is stationary), stationary before (< 5 m).
      {{4.0, 0.0}, 0.0, 0.5, TrajectoryBucket::straight, TrajectoryBucket::stationary},
      // 4 m to the side: beyond 2024's 2.5 m, within the older 5 m.
      {{80.0, 4.0}, 0.1, 10.0, TrajectoryBucket::straight_left, TrajectoryBucket::straight},
      // Back 3 m: a U-turn in 2024 (dx < 0), a left turn before (dx < -5).
      {{-3.0, 12.0}, pi, 5.0, TrajectoryBucket::left_u_turn, TrajectoryBucket::left_turn},
      // Turning left by 40 degrees yet ending to the right: 2024 goes by dy alone.
      {{30.0, -3.0}, 0.7, 8.0, TrajectoryBucket::right_turn, TrajectoryBucket::left_turn},
  };
  for (const Case& c : cases) {
    const ObjectPrediction o = shaped(c.end, c.heading, c.speed);
    TrajectoryBucket b{};
    ASSERT_TRUE(classify_trajectory(o.current, o.future, b, BucketRules::womd2024));
    EXPECT_EQ(b, c.rules_2024) << to_string(b) << " for (" << c.end.transpose() << ")";
    ASSERT_TRUE(classify_trajectory(o.current, o.future, b, BucketRules::mtr));
    EXPECT_EQ(b, c.rules_mtr) << to_string(b) << " for (" << c.end.transpose() << ")";
  }
  // The older version does not wrap the heading change: from 170 to -170
  // degrees is a 20-degree turn in 2024, -340 degrees before.
  ObjectPrediction across = shaped({80.0, 1.0}, 0.0, 10.0);
  across.current.heading_rad = 170.0 * pi / 180.0;
  const double c = std::cos(across.current.heading_rad), s = std::sin(across.current.heading_rad);
  for (GtState& g : across.future) {
    g.xy = Eigen::Vector2d(c * g.xy.x() - s * g.xy.y(), s * g.xy.x() + c * g.xy.y());
    g.heading_rad = -170.0 * pi / 180.0;
  }
  TrajectoryBucket b{};
  ASSERT_TRUE(classify_trajectory(across.current, across.future, b, BucketRules::womd2024));
  EXPECT_EQ(b, TrajectoryBucket::straight);
  ASSERT_TRUE(classify_trajectory(across.current, across.future, b, BucketRules::mtr));
  EXPECT_NE(b, TrajectoryBucket::straight);
  EXPECT_EQ(bucket_rules_from_string("mtr"), BucketRules::mtr);
  EXPECT_FALSE(bucket_rules_from_string("2019"));
}

TEST(MotionMetrics, AveragePrecisionWithTies) {
  // Ranked: 0.9 TP, 0.8 FP, 0.8 TP (tie: the FP counts first), 0.3 TP; 4 ground truths.
  const std::vector<PrEntry> entries = {{0.8, true}, {0.9, true}, {0.3, true}, {0.8, false}};
  // precision 1, 1/2, 2/3, 3/4; recall 1/4, 1/4, 2/4, 3/4; envelope 1, 3/4, 3/4, 3/4
  // AP = 1/4 * 1 + 1/4 * 3/4 + 1/4 * 3/4 = 0.625
  EXPECT_NEAR(average_precision(entries, 4), 0.625, 1e-12);
  // Were the tie broken TP first, AP would be 1/4 + 1/4 + 1/4 * 3/4 = 0.6875: the order matters.
  EXPECT_NEAR(average_precision({{0.9, true}, {0.8, true}, {0.3, true}}, 4), 0.75, 1e-12);
  EXPECT_TRUE(std::isnan(average_precision({}, 0)));
}

TEST(MotionMetrics, MapCountsDuplicateMatchesAsFalsePositivesSoftMapIgnoresThem) {
  ObjectPrediction o = straight_object(10.0);
  // Two matching modes: the lower-scored one is a duplicate.
  o.predictions = {offset_prediction(o, {0, 0.1}, 0.6), offset_prediction(o, {0, 0.2}, 0.4)};
  const MotionMetrics m = evaluate_motion({o});
  // mAP: entries 0.6 TP, 0.4 FP with 1 ground truth -> AP 1. Soft: same.
  EXPECT_NEAR(m.cells[0][2].map, 1.0, 1e-12);
  // A second object whose only mode misses, scored higher than the first's TP.
  ObjectPrediction miss = straight_object(10.0);
  miss.predictions = {offset_prediction(miss, {0, 50.0}, 1.0)};
  const MotionMetrics two = evaluate_motion({o, miss});
  // Entries: 1.0 FP (miss), 0.6 TP, 0.4 FP (duplicate), 2 ground truths.
  // mAP: precision 0, 1/2, 1/3 -> envelope 1/2 at recall 1/2: AP 0.25.
  EXPECT_NEAR(two.cells[0][2].map, 0.25, 1e-12);
  EXPECT_NEAR(two.cells[0][2].soft_map, 0.25, 1e-12);
  EXPECT_NEAR(two.cells[0][2].miss_rate, 0.5, 1e-12);
  EXPECT_EQ(two.cells[0][2].bucket_count[static_cast<int>(TrajectoryBucket::straight)], 2u);
}

TEST(MotionMetrics, TopModeCalibrationByHand) {
  // Four vehicles. Top scores (normalised) and whether that mode matches at 8 s:
  //   a: 0.75, hit; b: 0.75, miss (its second mode hits); c: 0.25 (uniform over 4), hit; d: 0.95, hit.
  auto object = [](std::vector<std::pair<double, double>> offsets_and_scores) {
    ObjectPrediction o = straight_object(10.0);
    for (const auto& [offset, score] : offsets_and_scores) o.predictions.push_back(offset_prediction(o, {0, offset}, score));
    return o;
  };
  const std::vector<ObjectPrediction> objects = {object({{0.1, 3.0}, {40.0, 1.0}}), object({{40.0, 0.75}, {0.1, 0.25}}),
                                                 object({{0.1, 0}, {40.0, 0}, {41.0, 0}, {42.0, 0}}), object({{0.1, 0.95}, {40.0, 0.05}})};
  const MotionMetrics m = evaluate_motion(objects);
  const MetricCell& c = m.cells[0][2];
  EXPECT_NEAR(c.top_mode_hit_rate, 0.75, 1e-12);
  EXPECT_NEAR(c.top_mode_confidence, (0.75 + 0.75 + 0.25 + 0.95) / 4, 1e-12);
  // Bins: [0.2, 0.3): c, hit rate 1, score 0.25 -> 0.75; [0.7, 0.8): a and b, hit rate 0.5, score 0.75 -> 0.25;
  // [0.9, 1.0]: d, 1 against 0.95 -> 0.05. ECE = (1 * 0.75 + 2 * 0.25 + 1 * 0.05) / 4.
  EXPECT_NEAR(c.top_mode_ece, (0.75 + 0.5 + 0.05) / 4, 1e-12);
  // Perfectly calibrated: a score of 1 that always hits.
  EXPECT_NEAR(evaluate_motion({object({{0.1, 1.0}})}).cells[0][2].top_mode_ece, 0.0, 1e-12);
}

TEST(MotionMetrics, InvariantToRotatingAndTranslatingTheScene) {
  std::vector<ObjectPrediction> scene;
  for (int i = 0; i < 5; ++i) {
    ObjectPrediction o = shaped({30.0 + 5 * i, 10.0 * (i - 2)}, 0.3 * (i - 2), 2.0 + 3 * i);
    o.agent_class = static_cast<AgentClass>(i % 3);
    o.predictions = {offset_prediction(o, {0.5 * i, -0.3}, 0.5), offset_prediction(o, {-2.0, 1.5}, 0.3),
                     offset_prediction(o, {4.0, 0.0}, 0.2)};
    scene.push_back(o);
  }
  const double angle = 1.234;
  const Eigen::Matrix2d rot = Eigen::Rotation2Dd(angle).toRotationMatrix();
  const Eigen::Vector2d shift(1234.5, -987.6);
  std::vector<ObjectPrediction> moved = scene;
  auto move = [&](GtState& s) {
    s.xy = rot * s.xy + shift;
    s.velocity_mps = rot * s.velocity_mps;
    s.heading_rad += angle;
  };
  for (ObjectPrediction& o : moved) {
    move(o.current);
    for (GtState& s : o.future) move(s);
    for (PredictedTrajectory& p : o.predictions) {
      for (auto& xy : p.xy) xy = rot * xy + shift;
    }
  }
  const MotionMetrics a = evaluate_motion(scene), b = evaluate_motion(moved);
  for (int c = 0; c < 3; ++c) {
    for (int h = 0; h < 3; ++h) {
      const MetricCell& x = a.cells[static_cast<std::size_t>(c)][static_cast<std::size_t>(h)];
      const MetricCell& y = b.cells[static_cast<std::size_t>(c)][static_cast<std::size_t>(h)];
      EXPECT_NEAR(x.min_ade_m, y.min_ade_m, 1e-6);
      EXPECT_NEAR(x.min_fde_m, y.min_fde_m, 1e-6);
      EXPECT_EQ(x.miss_rate, y.miss_rate);
      EXPECT_EQ(x.map, y.map);
      EXPECT_EQ(x.bucket_count, y.bucket_count);
    }
  }
}

TEST(MotionMetrics, BoxOverlap) {
  // Two 4 x 2 boxes side by side: 2 m apart touch, 1.99 m apart overlap.
  EXPECT_FALSE(boxes_overlap({0, 0}, 0, 4, 2, {0, 2.0}, 0, 4, 2));
  EXPECT_TRUE(boxes_overlap({0, 0}, 0, 4, 2, {0, 1.99}, 0, 4, 2));
  EXPECT_FALSE(boxes_overlap({0, 0}, 0, 4, 2, {4.01, 0}, 0, 4, 2));
  // Rotated 45 degrees: its corner reaches sqrt(2) * 1.5 ~ 2.12 m along x.
  EXPECT_TRUE(boxes_overlap({0, 0}, 0, 2, 2, {3.0, 0}, std::numbers::pi / 4, 3, 3));
  EXPECT_FALSE(boxes_overlap({0, 0}, 0, 2, 2, {3.2, 0}, std::numbers::pi / 4, 3, 3));
}

TEST(MotionMetrics, OverlapRateAgainstTheOthersGroundTruth) {
  // Object a drives along y = 0 and really stops at x = 30, behind b parked at
  // x = 40. a's top prediction drives on through b; its second mode stops at 30.
  ObjectPrediction a = straight_object(10.0), b = straight_object(0.0);
  for (GtState& s : a.future) s.xy.x() = std::min(s.xy.x(), 30.0);
  for (ObjectPrediction* o : {&a, &b}) {
    o->length_m = 4.5;
    o->width_m = 1.8;
    o->scene = 7;
  }
  for (GtState& s : b.future) s.xy = {40.0, 0.0};
  b.current.xy = {40.0, 0.0};
  a.predictions = {offset_prediction(a, {0, 0}, 0.9), offset_prediction(a, {0, 0}, 0.1)};
  for (int st = 0; st < kPredictionSteps; ++st) a.predictions[0].xy[static_cast<std::size_t>(st)].x() = 10.0 * 0.5 * (st + 1);
  b.predictions = {offset_prediction(b, {0, 0}, 1.0)};
  // a reaches x = 40 at 4 s: no overlap within 3 s, overlap by 5 s and 8 s.
  const MotionMetrics m = evaluate_motion({a, b});
  EXPECT_EQ(m.cells[0][0].overlap_rate, 0.0 / 2.0);  // b never moves into a either
  EXPECT_EQ(m.cells[0][1].overlap_rate, 0.5);
  EXPECT_EQ(m.cells[0][2].overlap_rate, 0.5);
  // Scoring a alone (a split by label) still checks it against b.
  const std::vector<std::size_t> only_a = {0};
  const MotionMetrics split = evaluate_motion({a, b}, &only_a);
  EXPECT_EQ(split.cells[0][2].overlap_rate, 1.0);
  EXPECT_EQ(split.cells[0][2].fde_count, 1u);
  // The same objects in different scenes never overlap.
  b.scene = 8;
  EXPECT_EQ(evaluate_motion({a, b}).cells[0][2].overlap_rate, 0.0);
  // Top prediction by score: swap the scores and a stops short.
  b.scene = 7;
  std::swap(a.predictions[0].score, a.predictions[1].score);
  EXPECT_EQ(evaluate_motion({a, b}).cells[0][2].overlap_rate, 0.0);
}

// Objects of 12 scenes, every class, several buckets, six modes each at
// random offsets with random scores (some matching, some not).
std::vector<ObjectPrediction> random_scenes(std::vector<std::uint32_t>& scene_of) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<ObjectPrediction> objects;
  for (std::uint32_t scene = 0; scene < 12; ++scene) {
    for (int k = 0; k < 9; ++k) {
      const double speed = 1.0 + 15.0 * unit(rng);
      ObjectPrediction o = shaped({8.0 * speed * (0.3 + unit(rng)), 30.0 * (unit(rng) - 0.5)}, 2.0 * (unit(rng) - 0.5), speed);
      o.agent_class = kAgentClasses[static_cast<std::size_t>(k % 3)];
      o.scene = scene;
      for (int m = 0; m < 6; ++m) {
        const double spread = 6.0 * unit(rng);
        o.predictions.push_back(offset_prediction(o, {spread * (unit(rng) - 0.5), spread * (unit(rng) - 0.5)}, unit(rng)));
      }
      objects.push_back(o);
      scene_of.push_back(scene);
    }
  }
  return objects;
}

TEST(MotionMetrics, ResampledMapWithUnitWeightsIsTheMap) {
  std::vector<std::uint32_t> scene_of;
  const std::vector<ObjectPrediction> objects = random_scenes(scene_of);
  const MotionMetrics m = evaluate_motion(objects);
  const auto resampled = MapResampler(objects, scene_of, BucketRules::womd2024).map(std::vector<double>(12, 1.0));
  for (std::size_t c = 0; c < 3; ++c) {
    for (std::size_t h = 0; h < 3; ++h) {
      ASSERT_TRUE(std::isfinite(m.cells[c][h].map));
      EXPECT_NEAR(resampled[c][h], m.cells[c][h].map, 1e-12) << "class " << c << " horizon " << h;
    }
  }
}

TEST(MotionMetrics, ResampledMapWeighsAScenesObjectsAsCopies) {
  std::vector<std::uint32_t> scene_of;
  const std::vector<ObjectPrediction> objects = random_scenes(scene_of);
  const std::vector<double> weight = {0, 1, 2, 3, 1, 0, 0, 2, 1, 1, 0, 1};
  std::vector<ObjectPrediction> copies;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    for (int k = 0; k < static_cast<int>(weight[scene_of[i]]); ++k) copies.push_back(objects[i]);
  }
  const MotionMetrics m = evaluate_motion(copies);
  const auto resampled = MapResampler(objects, scene_of, BucketRules::womd2024).map(weight);
  bool differs_from_unit = false;
  const auto unit = MapResampler(objects, scene_of, BucketRules::womd2024).map(std::vector<double>(12, 1.0));
  for (std::size_t c = 0; c < 3; ++c) {
    for (std::size_t h = 0; h < 3; ++h) {
      EXPECT_NEAR(resampled[c][h], m.cells[c][h].map, 1e-12) << "class " << c << " horizon " << h;
      differs_from_unit |= std::abs(resampled[c][h] - unit[c][h]) > 1e-6;
    }
  }
  EXPECT_TRUE(differs_from_unit);  // the weights matter for this fixture
}

TEST(MotionMetrics, ResamplerRejectsMismatchedSceneIndices) {
  std::vector<std::uint32_t> scene_of;
  const std::vector<ObjectPrediction> objects = random_scenes(scene_of);
  scene_of.pop_back();
  EXPECT_THROW(MapResampler(objects, scene_of, BucketRules::womd2024), std::invalid_argument);
}

}  // namespace
}  // namespace intentloop
