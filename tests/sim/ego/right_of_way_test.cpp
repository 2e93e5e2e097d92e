// The proposal planner (sim/ego/pdm_planner.hpp): the risk budget, the right
// of way's weight on violation modes, the emergency brake; and the right of
// way itself read from SUMO on a built priority junction.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/ego/pdm_planner.hpp"
#include "sim/ego/right_of_way.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {
TEST(RightOfWay, RedYieldsThenTheRequestBitsDecideAndOtherJunctionsAreUnrelated) {
  const JunctionLink major{"C", "WC_0", "CE_0", 'M', false, 20.0}, minor{"C", "SC_0", "CN_0", 'm', false, 20.0};
  EXPECT_EQ(right_of_way(major, {}, minor, {"WC_0"}), RightOfWay::agent_yields);
  EXPECT_EQ(right_of_way(minor, {"WC_0"}, major, {}), RightOfWay::ego_yields);
  EXPECT_EQ(right_of_way(major, {}, minor, {}), RightOfWay::unrelated);
  JunctionLink red = major;
  red.state = 'r';
  EXPECT_EQ(right_of_way(minor, {"WC_0"}, red, {}), RightOfWay::agent_yields);
  JunctionLink elsewhere = minor;
  elsewhere.junction = "D";
  EXPECT_EQ(right_of_way(major, {}, elsewhere, {"WC_0"}), RightOfWay::unrelated);
  EXPECT_EQ(junction_of_internal_lane(":C_3_0"), "C");
  EXPECT_EQ(junction_of_internal_lane(":cluster_12_34_3_0"), "cluster_12_34");
  EXPECT_EQ(junction_of_internal_lane("WC_0"), "");
  EXPECT_TRUE(committed_to({"C", "a", "b", 'm', false, 10.0}, 10.0, 3.0));   // 100 > 60
  EXPECT_FALSE(committed_to({"C", "a", "b", 'm', false, 20.0}, 10.0, 3.0));  // 100 < 120
  EXPECT_TRUE(committed_to({"C", "a", "b", 'm', true, 0.0}, 2.0, 3.0));
  EXPECT_FALSE(committed_to({"C", "a", "b", 'm', true, 0.0}, 0.0, 3.0)) << "waiting inside the junction, it yields";
}
}  // namespace
}  // namespace intentloop
