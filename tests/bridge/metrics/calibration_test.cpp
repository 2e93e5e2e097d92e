// Temperature scaling of the top mode (bridge/metrics/calibration.hpp) on
// fixtures whose best temperature is known in closed form.

#include <gtest/gtest.h>

#include <cmath>

#include "bridge/metrics/calibration.hpp"
#include "predictor/predictor.hpp"

namespace intentloop {
namespace {

// A vehicle along +x at 10 m/s; two modes scored `top` and 1 - top, the top
// one on the ground truth when `hit`, else 40 m to the side (the other mode on it).
ObjectPrediction two_mode_object(double top, bool hit) {
  ObjectPrediction o;
  o.current = {{0, 0}, 0.0, {10, 0}, true};
  for (int i = 0; i < 80; ++i) o.future[static_cast<std::size_t>(i)] = {{1.0 * (i + 1), 0}, 0.0, {10, 0}, true};
  auto mode = [&](double offset_m, double score) {
    PredictedTrajectory p;
    for (int s = 0; s < kPredictionSteps; ++s) p.xy[static_cast<std::size_t>(s)] = o.future[static_cast<std::size_t>(future_index_of(s))].xy + Eigen::Vector2d(0, offset_m);
    p.score = score;
    return p;
  };
  o.predictions = {mode(hit ? 0.0 : 40.0, top), mode(hit ? 40.0 : 0.0, 1.0 - top)};
  return o;
}

std::vector<ObjectPrediction> objects_with(double top, int hits, int misses) {
  std::vector<ObjectPrediction> out;
  for (int i = 0; i < hits + misses; ++i) out.push_back(two_mode_object(top, i < hits));
  return out;
}

// With scores s and 1 - s, the tempered top probability is 1 / (1 + ((1 - s) / s)^(1/T));
// the log loss is least where it equals the hit rate h: T = ln((1 - s) / s) / ln((1 - h) / h).
double closed_form_temperature(double s, double h) { return std::log((1 - s) / s) / std::log((1 - h) / h); }

TEST(Calibration, AnOverconfidentTopModeIsFlattened) {
  const std::vector<ObjectPrediction> objects = objects_with(0.9, 60, 40);  // claims 0.9, hits 0.6
  const TemperatureFit f = fit_top_mode_temperature(objects, AgentClass::vehicle);
  ASSERT_TRUE(f.fitted);
  EXPECT_EQ(f.objects, 100u);
  EXPECT_NEAR(f.hit_rate, 0.6, 1e-12);
  EXPECT_NEAR(f.temperature, closed_form_temperature(0.9, 0.6), 1e-3);
  EXPECT_NEAR(f.confidence_before, 0.9, 1e-12);
  EXPECT_NEAR(f.confidence_after, 0.6, 1e-4);
  EXPECT_LT(f.log_loss_after, f.log_loss_before);
  EXPECT_NEAR(f.ece_before, 0.3, 1e-12);
  EXPECT_LT(f.ece_after, 1e-3);
  // The predictor's own tempering, scored by evaluate_motion: the top mode now claims what it hits.
  std::vector<ObjectPrediction> tempered = objects;
  for (ObjectPrediction& o : tempered) {
    std::vector<Trajectory> modes(o.predictions.size());
    for (std::size_t m = 0; m < modes.size(); ++m) modes[m].score = o.predictions[m].score;
    temper_scores(modes, f.temperature);
    for (std::size_t m = 0; m < modes.size(); ++m) o.predictions[m].score = modes[m].score;
  }
  const MotionMetrics m = evaluate_motion(tempered);
  const MetricCell& c = m.cells[0][2];
  EXPECT_NEAR(c.top_mode_confidence, 0.6, 1e-4);
  EXPECT_LT(c.top_mode_ece, 1e-3);
}

TEST(Calibration, AnUnderconfidentTopModeIsSharpened) {
  const TemperatureFit f = fit_top_mode_temperature(objects_with(0.6, 90, 10), AgentClass::vehicle);
  EXPECT_NEAR(f.temperature, closed_form_temperature(0.6, 0.9), 1e-3);
  EXPECT_LT(f.temperature, 1.0);
  EXPECT_NEAR(f.confidence_after, 0.9, 1e-4);
}

TEST(Calibration, TooFewObjectsOrAnotherClassKeepTemperatureOne) {
  const TemperatureFit few = fit_top_mode_temperature(objects_with(0.9, 20, 10), AgentClass::vehicle);
  EXPECT_FALSE(few.fitted);
  EXPECT_EQ(few.temperature, 1.0);
  EXPECT_EQ(few.objects, 30u);
  const TemperatureFit none = fit_top_mode_temperature(objects_with(0.9, 60, 40), AgentClass::cyclist);
  EXPECT_EQ(none.objects, 0u);
  EXPECT_EQ(none.temperature, 1.0);
}

TEST(Calibration, TemperingKeepsTheOrderAndSumsToOne) {
  std::vector<Trajectory> modes(3);
  modes[0].score = 0.5, modes[1].score = 0.3, modes[2].score = 0.2;
  temper_scores(modes, 2.0);
  EXPECT_NEAR(modes[0].score + modes[1].score + modes[2].score, 1.0, 1e-12);
  EXPECT_GT(modes[0].score, modes[1].score);
  EXPECT_GT(modes[1].score, modes[2].score);
  EXPECT_LT(modes[0].score, 0.5);  // flatter
  EXPECT_NEAR(modes[0].score / modes[1].score, std::sqrt(0.5 / 0.3), 1e-12);
}

}  // namespace
}  // namespace intentloop
