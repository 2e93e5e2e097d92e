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

TEST_F(Bridge, TheSamplerThreadWritesWhatTheSampleCutterCutsWithTheLabelsOfTheirStep) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const SumoNet net = load_sumo_net(c.net_file);
  const std::vector<Frame> frames = run_frames(c);
  const std::vector<Sample> serial = cut_samples(c, frames);
  ASSERT_GT(serial.size(), 50u);
  const std::string labelled = serial.front().agent_id;  // said to speed at every sample time
  const auto out = dir / "sampled.h5";
  {
    DatasetWriter writer(out, {.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s});
    const std::uint16_t run = writer.add_run({c.name, c.hash, c.seed, c.net_file.string(), scenario_file().string()});
    DeviationLabeller deviations;
    RunSampler sampler(net, writer, deviations, store_params(c), run, "tiny seed 7");
    std::size_t completing = 0;
    for (const Frame& f : frames) {
      std::vector<AgentViolationLabel> labels;
      if (sampler.completes_samples(f.step)) {
        ++completing;
        labels.push_back({labelled, {ViolationType::speeding, ViolationPhase::over_limit, sampler.sample_time_s(f.step)}});
      }
      sampler.push(f, std::move(labels));
    }
    const RunSamples done = sampler.finish();
    EXPECT_EQ(done.samples, serial.size());
    EXPECT_EQ(done.signals.times_s.size(), completing);
    EXPECT_EQ(done.samples_by_violation.at("speeding") + done.samples_by_violation.at("none"), serial.size());
    writer.add_events(done.events, run);
    writer.add_signals(done.signals, run);
    writer.commit();
  }
  const Dataset ds = read_dataset(out);
  ASSERT_EQ(ds.samples.size(), serial.size());
  std::size_t speeding = 0, with_deviation = 0;
  for (std::size_t i = 0; i < serial.size(); ++i) {
    const Sample& s = ds.samples[i];
    expect_same(s, serial[i]);
    if (s.agent_id == labelled) {
      ++speeding;
      EXPECT_EQ(s.violation, ViolationType::speeding) << s.time_s;
      EXPECT_EQ(s.violation_phase, ViolationPhase::over_limit) << s.time_s;
      EXPECT_EQ(s.violation_start_s, s.time_s);  // the label of the step that completed this sample, not of another
    } else {
      EXPECT_EQ(s.violation, ViolationType::none) << s.agent_id;
    }
    with_deviation += std::isfinite(s.deviation_m);
  }
  EXPECT_GT(speeding, 1u);
  EXPECT_GT(with_deviation, 10u);  // labelled on the sampler's thread too
}

TEST_F(Bridge, ABadFrameFailsTheSamplerNamingTheRunAndTheAgentAndLeavesNoFile) {
  const CompiledScenario c = build_scenario(load_scenario(scenario_file()), 7, cache());
  const SumoNet net = load_sumo_net(c.net_file);
  std::vector<Frame> frames = run_frames(c);
  const std::size_t bad_index = frames.size() * 3 / 4;
  const std::size_t before = cut_samples(c, std::span(frames).first(bad_index)).size();  // of the frames before the bad one
  ASSERT_GT(before, 0u);
  Frame& bad = frames[bad_index];
  ASSERT_FALSE(bad.agents.empty());
  bad.agents.front().heading_rad = std::numeric_limits<double>::quiet_NaN();
  const std::string agent = bad.agents.front().id;
  const auto out = dir / "bad.h5";
  std::string error;
  {
    DatasetWriter writer(out, {.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s});
    const std::uint16_t run = writer.add_run({c.name, c.hash, c.seed, c.net_file.string(), scenario_file().string()});
    DeviationLabeller deviations;
    RunSampler sampler(net, writer, deviations, store_params(c), run, "tiny.yaml seed 7");
    try {
      for (const Frame& f : frames) sampler.push(f);
      sampler.finish();
    } catch (const std::runtime_error& e) {
      error = e.what();
    }
    EXPECT_EQ(sampler.samples(), before);  // what came before was cut, and nothing after
  }
  EXPECT_NE(error.find("tiny.yaml seed 7: agent '" + agent + "'"), std::string::npos) << error;
  EXPECT_NE(error.find("non-finite heading"), std::string::npos) << error;
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(leftovers(dir.path()));
}

TEST_F(Bridge, SignalStatesAtEverySampleTime) {
  const Scenario s = load_scenario(scenario_file());
  RecordOptions options;
  options.cache_dir = cache();
  options.progress = false;
  const auto out = dir / "signals.h5";
  record_dataset(s, options, out);
  const Dataset ds = read_dataset(out, false);
  ASSERT_EQ(ds.signals.size(), 1u);
  const DatasetSignals& sig = ds.signals[0];
  ASSERT_GT(sig.links.size(), 10u);
  ASSERT_EQ(sig.states.size(), sig.times_s.size() * sig.links.size());
  // One row per sample time, and every sample's time has one.
  std::set<double> sample_times;
  for (const Sample& x : ds.samples) sample_times.insert(x.time_s);
  for (double t : sample_times) EXPECT_TRUE(std::binary_search(sig.times_s.begin(), sig.times_s.end(), t)) << t;
  bool red = false, green = false;
  for (char c : sig.states) {
    EXPECT_NE(std::string("rygGsuoO").find(c), std::string::npos) << int(c);
    red |= c == 'r';
    green |= c == 'g' || c == 'G';
  }
  EXPECT_TRUE(red && green);
  // SUMO itself, on the net alone, shows the same states at the same times.
  const ProcessResult check = run_process({system_python(), std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/check_signals.py",
                                           out.string()},
                                          {.check = false});
  EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;
}
}  // namespace
}  // namespace intentloop
