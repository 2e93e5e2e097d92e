// The SUMO bridge with real SUMO: scenarios, both backends, sampling, datasets
// and failures. Each test simulates a few seconds.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/types.h>

#include <atomic>
#include <cmath>
#include <numbers>
#include <cstring>
#include <chrono>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <span>
#include <thread>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/heading.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/process.hpp"
#include "common/math_util.hpp"
#include "bridge/data/state_tracks.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "bridge/data/sample_cutter.hpp"
#include "sim/record/record.hpp"
#include "sim/record/run_sampler.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

#include "tests/support/bridge_fixture.hpp"

namespace intentloop {
namespace {
using test::ScratchDir;

TEST(Heading, FollowsTheBodyAtACarsYawRate) {
  // A 30 degree jump at 10 m/s is spread over steps no larger than the bound;
  // a slow turn is followed exactly.
  const double jump = 30.0 * std::numbers::pi / 180.0, dt = 0.1, length = 5.0;
  const double step = max_heading_step_rad(10.0, length, dt, 10.0);
  EXPECT_GT(step, 0.02);
  // Centre lateral acceleration (v + L/2 w) w stays within the bound at that step.
  EXPECT_LE((10.0 + 0.5 * length * step / dt) * step / dt, HeadingLimits{}.max_lateral_accel_mps2 + 1e-9);
  // A standing car does not turn, whatever its front does; a slow one turns
  // no tighter than its turning circle.
  EXPECT_EQ(max_heading_step_rad(0.5, length, dt, 0.0), 0.0);
  EXPECT_NEAR(max_heading_step_rad(1.0, length, dt, 1.0), dt * 1.0 / HeadingLimits{}.min_turn_radius_m, 1e-12);
  EXPECT_LE(max_heading_step_rad(30.0, length, dt, 30.0), HeadingLimits{}.max_step_rad);
  double h = 0.0;
  int steps = 0;
  while (std::abs(h - jump) > 1e-12 && steps < 100) {
    const double next = follow_heading_rad(h, jump, 10.0, length, dt, 10.0);
    EXPECT_LE(std::abs(next - h), step + 1e-12);
    h = next;
    ++steps;
  }
  EXPECT_EQ(steps, static_cast<int>(std::ceil(jump / step)));
  EXPECT_DOUBLE_EQ(follow_heading_rad(0.1, 0.1 + 0.5 * step, 10.0, length, dt, 10.0), 0.1 + 0.5 * step);
  // Across the +-pi seam, the short way round (through pi, not back through 0).
  EXPECT_NEAR(angle_difference_rad(follow_heading_rad(3.1, -3.1, 10.0, length, dt, 10.0), 3.1), step, 1e-12);
}
}  // namespace
}  // namespace intentloop
