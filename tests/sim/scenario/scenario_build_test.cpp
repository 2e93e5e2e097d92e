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

TEST_F(Bridge, ScenarioBuildIsCachedAndHashed) {
  const Scenario s = load_scenario(scenario_file());
  const CompiledScenario a = build_scenario(s, 1, cache());
  const auto stamp = std::filesystem::last_write_time(a.sumocfg);
  const CompiledScenario b = build_scenario(s, 1, cache());
  EXPECT_EQ(a.dir, b.dir);
  EXPECT_EQ(std::filesystem::last_write_time(b.sumocfg), stamp);  // reused, not rebuilt
  const CompiledScenario c = build_scenario(s, 2, cache());
  EXPECT_NE(a.dir, c.dir);
  EXPECT_EQ(a.net_file, c.net_file);  // one net for every seed
  EXPECT_TRUE(std::filesystem::exists(a.dir / "vehicle.rou.xml"));
  EXPECT_TRUE(std::filesystem::exists(a.dir / "pedestrian.rou.xml"));
  EXPECT_FALSE(leftovers(cache()));
}
}  // namespace
}  // namespace intentloop
