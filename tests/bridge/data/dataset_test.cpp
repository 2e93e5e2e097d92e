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

TEST_F(Bridge, SameSeedSameBytesOtherSeedOtherBytes) {
  const Scenario s = load_scenario(scenario_file());
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  options.seeds = {3, 4};
  record_dataset(s, options, dir / "a.h5");
  record_dataset(s, options, dir / "b.h5");
  options.seeds = {5, 4};
  record_dataset(s, options, dir / "c.h5");
  EXPECT_EQ(test::read_bytes(dir / "a.h5"), test::read_bytes(dir / "b.h5"));
  EXPECT_NE(test::read_bytes(dir / "a.h5"), test::read_bytes(dir / "c.h5"));
  const DatasetSummary summary = summarize_dataset(dir / "a.h5");
  EXPECT_EQ(summary.seeds, (std::vector<std::uint64_t>{3, 4}));
  EXPECT_GT(summary.samples_by_class[0], 0u);
  EXPECT_GT(summary.samples_by_class[2], 0u);
}

TEST_F(Bridge, SameBytesFromANetCompiledAnotherTime) {
  // netgenerate writes the date into the net; the dataset must not carry it.
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  const Scenario s = load_scenario(scenario_file());
  record_dataset(s, options, dir / "first.h5");
  std::filesystem::remove_all(cache());
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // the date has whole seconds
  record_dataset(s, options, dir / "second.h5");
  EXPECT_TRUE(test::read_bytes(dir / "first.h5") == test::read_bytes(dir / "second.h5"));  // not EXPECT_EQ: it would print megabytes
}

TEST_F(Bridge, DatasetReadsBackEqualToTheSamples) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const auto samples = run_samples(c, SumoBackend::libsumo);
  ASSERT_GT(samples.size(), 50u);
  {
    DatasetWriter w(dir / "d.h5", {.step_length_s = 0.1, .sample_every_s = 1.0});
    const auto run = w.add_run({"tiny", c.hash, 7, c.net_file.string(), "scenario.yaml"});
    // Batches by sample time, as record writes them.
    std::vector<Sample> batch;
    for (const Sample& s : samples) {
      if (!batch.empty() && batch.back().time_s != s.time_s) {
        w.write(batch, run);
        batch.clear();
      }
      batch.push_back(s);
    }
    w.write(batch, run);
    w.commit();
  }
  const Dataset ds = read_dataset(dir / "d.h5");
  ASSERT_EQ(ds.samples.size(), samples.size());
  ASSERT_EQ(ds.runs.size(), 1u);
  EXPECT_EQ(ds.runs[0].scenario_hash, c.hash);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    expect_same(samples[i], ds.samples[i]);
    EXPECT_EQ(ds.samples[i].seed, 7u);
  }
  // A neighbour's future is that agent's own: equal to its sample's where it is
  // a target too, and present for agents too young to be targets.
  std::map<std::pair<double, std::string>, const Sample*> target;
  for (const Sample& s : ds.samples) target[{s.time_s, s.agent_id}] = &s;
  std::size_t compared = 0, young_with_future = 0;
  for (const Sample& s : ds.samples) {
    for (const Neighbour& nb : s.neighbours) {
      const auto it = target.find({s.time_s, nb.id});
      if (it == target.end()) {
        young_with_future += nb.future().valid[0];
        continue;
      }
      EXPECT_EQ(std::memcmp(nb.future().states.data(), it->second->future.data(), sizeof(it->second->future)), 0) << nb.id;
      EXPECT_EQ(nb.future().valid, it->second->future_valid) << nb.id;
      ++compared;
    }
  }
  EXPECT_GT(compared, 100u);
  EXPECT_GT(young_with_future, 0u);
}
}  // namespace
}  // namespace intentloop
