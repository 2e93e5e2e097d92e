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

TEST_F(Bridge, BrokenRouteFileFailsWithSumosMessageAndNoOutput) {
  test::write_text(dir.path(), "broken.rou.xml", "<routes><vehicle id=\"v\" depart=\"0\"><route edges=\"nosuchedge\"/></vehicle></routes>");
  std::string text = kSmallScenario;
  text.replace(text.find("  vehicle: {period: 1.0}"), 24, "  vehicle: {routes: [broken.rou.xml]}");
  const Scenario s = load_scenario(scenario_file(text));
  for (SumoBackend backend : {SumoBackend::libsumo, SumoBackend::libtraci}) {
    RecordOptions options;
    options.cache_dir = cache();
    options.progress = false;
    options.session.backend = backend;
    try {
      record_dataset(s, options, dir / "out.h5");
      ADD_FAILURE() << "expected a SumoError";
    } catch (const SumoError& e) {
      EXPECT_NE(std::string(e.what()).find("nosuchedge"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(dir / "out.h5"));
    EXPECT_FALSE(leftovers(dir.path()));
  }
}

// The pid of a `sumo` child of this process, or -1.
pid_t sumo_child() {
  for (const auto& entry : std::filesystem::directory_iterator("/proc")) {
    std::ifstream stat(entry.path() / "stat");
    std::string pid, comm, state;
    long ppid = 0;
    if (!(stat >> pid >> comm >> state >> ppid)) continue;
    if (ppid == ::getpid() && comm == "(sumo)") return static_cast<pid_t>(std::stol(pid));
  }
  return -1;
}

TEST_F(Bridge, AFailedSeedProcessFailsTheRecordingAndLeavesNoFile) {
  const Scenario s = load_scenario(scenario_file());
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  options.seeds = {1, 2, 3};
  const auto out = dir / "merged.h5";
  // Seed 2's process fails; the others would succeed (sh writes nothing, so they would not merge either).
  const SeedRecorder command = [](std::uint64_t seed, const std::filesystem::path&) -> std::vector<std::string> {
    if (seed == 2) return {"sh", "-c", "echo 'SUMO died' >&2; exit 3"};
    return {"true"};
  };
  try {
    record_seeds_in_parallel(s, options, out, 2, command);
    ADD_FAILURE() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("seed 2"), std::string::npos) << what;
    EXPECT_NE(what.find("SUMO died"), std::string::npos) << what;
  }
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(leftovers(dir.path()));
  // In one process, libsumo refuses several seeds with violations instead of crashing in SUMO.
  Scenario with = s;
  with.violations.types.push_back({});
  with.violations.types.back().type = ViolationType::speeding;
  with.violations.types.back().fraction = 0.1;
  EXPECT_THROW(record_dataset(with, options, out), std::invalid_argument);
}

TEST_F(Bridge, SumoKilledMidRunIsAClearErrorAndLeavesNoFile) {
  std::string text = kSmallScenario;
  text.replace(text.find("duration: 20"), 12, "duration: 600");
  const Scenario s = load_scenario(scenario_file(text));
  build_scenario(s, 7, cache());  // so that the kill lands while simulating
  std::atomic<bool> killed{false};
  std::thread killer([&] {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < deadline) {
      if (const pid_t pid = sumo_child(); pid > 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(800));
        ::kill(pid, SIGKILL);
        killed = true;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  options.seeds = {7};
  options.session.backend = SumoBackend::libtraci;
  std::string message;
  try {
    record_dataset(s, options, dir / "killed.h5");
  } catch (const SumoError& e) {
    message = e.what();
  }
  killer.join();
  ASSERT_TRUE(killed);
  EXPECT_NE(message.find("killed by signal 9"), std::string::npos) << message;
  // Killed during a step or during a command on one vehicle (the corner governor's top speeds): either names the time.
  EXPECT_NE(message.find(" at t = "), std::string::npos) << message;
  EXPECT_FALSE(std::filesystem::exists(dir / "killed.h5"));
  EXPECT_FALSE(leftovers(dir.path()));
}
}  // namespace
}  // namespace intentloop
