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

TEST_F(Bridge, NonFiniteStatesNameTheAgent) {
  SampleCutter store({});
  Frame f;
  f.step = 1;
  f.time_s = 0.1;
  AgentState a;
  a.id = "veh7";
  a.centre_m.x() = std::nan("");
  f.agents.push_back(a);
  try {
    store.push(f);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("veh7"), std::string::npos);
  }
}
}  // namespace
}  // namespace intentloop
