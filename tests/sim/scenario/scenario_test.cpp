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

TEST_F(Bridge, UnknownKeysAndBadValuesNameTheKeyAndLine) {
  auto expect_error = [&](const std::string& text, const std::vector<std::string>& fragments) {
    try {
      load_scenario(scenario_file(text));
      ADD_FAILURE() << "expected a ScenarioError";
    } catch (const ScenarioError& e) {
      for (const auto& f : fragments) EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
    }
  };
  std::string typo = kSmallScenario;
  typo.replace(typo.find("  lanes: 2"), 10, "  lane: 2");
  expect_error(typo, {"scenario.yaml:6", "unknown key 'network.lane'"});
  std::string bad = kSmallScenario;
  bad.replace(bad.find("duration: 20"), 12, "duration: soon");
  expect_error(bad, {"scenario.yaml:13", "'duration'", "soon"});
  expect_error("network: {file: nowhere.net.xml}\ndemand: {vehicle: {period: 1}}\n", {"nowhere.net.xml", "does not exist"});
  expect_error("network: {generate: hexagon}\ndemand: {vehicle: {period: 1}}\n", {"'network.generate'"});
  expect_error("network: {generate: grid}\n", {"missing key 'demand'"});
  expect_error("network: {generate: grid}\ndemand: {vehicle: {period: 1}}\nwarmup: 100\nduration: 50\n", {"'warmup'"});
  std::string coarse = kSmallScenario;
  coarse.replace(coarse.find("step_length: 0.1"), 16, "step_length: 0.2");
  expect_error(coarse, {"scenario.yaml:15", "'step_length' must be 0.1 s", "got 0.2"});
  std::string lane_change = kSmallScenario + std::string("lane_change_duration: -1\n");
  expect_error(lane_change, {"scenario.yaml:18", "'lane_change_duration' must be non-negative"});
  expect_error("network: {generate: grid, internal_junction_vehicle_width: 0}\ndemand: {vehicle: {period: 1}}\n",
               {"'network.internal_junction_vehicle_width'"});
  expect_error("[1, 2", {"malformed YAML"});
  EXPECT_THROW(load_scenario(dir / "missing.yaml"), ScenarioError);
}

TEST(SeedList, Parses) {
  EXPECT_EQ(parse_seed_list("1-3,7"), (std::vector<std::uint64_t>{1, 2, 3, 7}));
  EXPECT_THROW(parse_seed_list("3-1"), std::invalid_argument);
  EXPECT_THROW(parse_seed_list("x"), std::invalid_argument);
}
}  // namespace
}  // namespace intentloop
