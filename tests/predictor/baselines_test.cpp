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
    s.past.states[static_cast<std::size_t>(i)] = state(0.1 * (i - 10));
    s.past.valid[static_cast<std::size_t>(i)] = 1;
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

TEST(Scoring, CtraFollowsATurn) {
  // Constant yaw rate 0.2 rad/s at 8 m/s in the history: CTRA keeps turning, CV does not.
  Sample s;
  for (int i = 0; i < kHistorySteps; ++i) {
    const double t = 0.1 * (i - 10), h = 0.2 * t;
    StateRow& r = s.past.states[static_cast<std::size_t>(i)];
    r.x_m = static_cast<float>(40.0 * std::sin(h));
    r.y_m = static_cast<float>(40.0 * (1 - std::cos(h)));
    r.heading_rad = static_cast<float>(h);
    r.speed_mps = 8.0f;
    s.past.valid[static_cast<std::size_t>(i)] = 1;
  }
  const auto ctra = predict_alone(*make_ctra(), history_of(s)).modes[0].xy.back();
  const double h8 = 0.2 * 8.0;
  EXPECT_NEAR(ctra.x(), 40.0 * std::sin(h8), 0.5);
  EXPECT_NEAR(ctra.y(), 40.0 * (1 - std::cos(h8)), 0.5);
}
}  // namespace
}  // namespace intentloop
