// The ego's planner and the closed-loop metrics on hand-built fixtures: IDM,
// the jerk-bounded stop, the conflict check, collisions and their fault, TTC,
// comfort, hard brakes, false alarms and the combined score.

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "bridge/sumo/process.hpp"

#include "sim/ego/closed_loop_metrics.hpp"
#include "sim/ego/oracle.hpp"
#include "sim/ego/planner.hpp"

namespace intentloop {
namespace {
TEST(Oracle, AbsentStepsAreFilledBetweenKnownOnesAndAfterTheLastAtItsVelocity) {
  // Known at steps 1-2 and 5 (x = 1, 2, 5), absent at 3-4 and from step 6 (it left at 1 m per step).
  std::vector<double> xy(2 * kFutureSteps, std::nan(""));
  for (const int k : {1, 2, 5}) {
    xy[2 * (k - 1)] = k;
    xy[2 * (k - 1) + 1] = 0.0;
  }
  const FuturePath t = filled_path(Eigen::Vector2d::Zero(), xy.data());
  for (int k = 1; k <= kFutureSteps; ++k) EXPECT_NEAR(t[static_cast<std::size_t>(k - 1)].x(), k, 1e-12) << "step " << k;
  // Never in the simulation after now: it stays where it is.
  const std::vector<double> none(2 * kFutureSteps, std::nan(""));
  const FuturePath standing = filled_path(Eigen::Vector2d(3.0, 4.0), none.data());
  EXPECT_EQ(standing.back(), Eigen::Vector2d(3.0, 4.0));
  // Shifted by 5 ticks: step k is old step k + 5, and past the end it goes on at its last velocity.
  const FuturePath later = shifted_path(t, 5);
  EXPECT_NEAR(later[0].x(), 6.0, 1e-12);
  EXPECT_NEAR(later.back().x(), 85.0, 1e-12);
}

TEST(Oracle, AFutureHoldsWhileTheEgoKeepsToItsPlanForAFewTicksAndForTheAgentsItSaw) {
  std::vector<PlannedPose> plan;
  for (int k = 1; k <= kFutureSteps; ++k) plan.push_back({Eigen::Vector2d(k * 1.0, 0.0), 0.0, k * 1.0, 10.0});
  ForeseenFutures f;
  const OracleTolerances tol;
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d::Zero(), 10.0, 5.0, tol), 0) << "nothing foreseen yet";
  f.keep(5.0, plan, {"a"}, {Eigen::Vector2d::Zero()}, std::vector<double>(2 * kFutureSteps, 1.0));
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(3.1, 0.0), 10.1, 5.3, tol), 3);  // on plan, 3 ticks on
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(3.5, 0.0), 10.0, 5.3, tol), 0) << "0.5 m off the plan";
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(3.0, 0.0), 9.5, 5.3, tol), 0) << "0.5 m/s slower than planned";
  EXPECT_EQ(f.ticks_it_holds({"a", "b"}, Eigen::Vector2d(3.0, 0.0), 10.0, 5.3, tol), 0) << "b was not foreseen";
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d(11.0, 0.0), 10.0, 6.1, tol), 0) << "11 ticks: too old";
  EXPECT_EQ(f.ticks_it_holds({"a"}, Eigen::Vector2d::Zero(), 10.0, 5.0, tol), 0) << "the same tick";
  EXPECT_THROW(f.keep(6.0, plan, {"a", "b"}, {Eigen::Vector2d::Zero()}, {}), std::invalid_argument);
}
}  // namespace
}  // namespace intentloop
