#pragma once
// What the SUMO-backed bridge and record tests share: a small scenario, a
// fixture with a scratch folder, and a run's frames and samples.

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

namespace intentloop {

using test::ScratchDir;

inline constexpr const char* kSmallScenario = R"(name: tiny
network:
  generate: grid
  size: 3
  block_length: 80
  lanes: 2
  junction_type: traffic_light
  sidewalks: true
  crossings: true
demand:
  vehicle: {period: 1.0}
  pedestrian: {period: 3.0}
duration: 20
warmup: 2
step_length: 0.1
sample_every: 1.0
seed: 7
)";

class Bridge : public ::testing::Test {
 protected:
  ScratchDir dir{"bridge"};
  std::filesystem::path scenario_file(const std::string& text = kSmallScenario) {
    return test::write_text(dir.path(), "scenario.yaml", text);
  }
  std::filesystem::path cache() const { return dir / "cache"; }
  bool leftovers(const std::filesystem::path& folder) const {
    for (const auto& e : std::filesystem::recursive_directory_iterator(folder)) {
      if (e.path().string().find(".tmp.") != std::string::npos) return true;
    }
    return false;
  }
};

inline SampleCutterParams store_params(const CompiledScenario& c) {
  return {.step_length_s = c.step_length_s, .sample_every_s = c.sample_every_s, .warmup_s = c.warmup_s, .end_s = c.duration_s,
          .seed = c.seed};
}

// The frames of a whole run, to feed to more than one consumer.
inline std::vector<Frame> run_frames(const CompiledScenario& c, SumoBackend backend = SumoBackend::libsumo) {
  auto session = open_session(c.sumocfg, {.backend = backend});
  std::vector<Frame> frames;
  const auto steps = static_cast<int>(std::lround(c.duration_s / c.step_length_s));
  for (int i = 0; i < steps; ++i) frames.push_back(session->step());
  return frames;
}

// What a track store cuts from `frames`, in order.
inline std::vector<Sample> cut_samples(const CompiledScenario& c, std::span<const Frame> frames) {
  SampleCutter store(store_params(c));
  std::vector<Sample> all;
  for (const Frame& f : frames) {
    store.push(f);
    for (Sample& s : store.take_ready()) all.push_back(std::move(s));
  }
  return all;
}

inline std::vector<Sample> run_samples(const CompiledScenario& c, SumoBackend backend) { return cut_samples(c, run_frames(c, backend)); }

// Field by field: Past has padding bytes that memcmp would compare.
inline bool same_past(const Past& a, const Past& b) {
  return std::memcmp(a.states.data(), b.states.data(), sizeof(a.states)) == 0 && a.valid == b.valid;
}

inline void expect_same(const Sample& a, const Sample& b) {
  ASSERT_EQ(a.agent_id, b.agent_id);
  EXPECT_EQ(a.agent_class, b.agent_class);
  EXPECT_EQ(a.vclass, b.vclass);
  EXPECT_DOUBLE_EQ(a.time_s, b.time_s);
  EXPECT_EQ(a.lane_id, b.lane_id);
  EXPECT_TRUE(same_past(a.past, b.past)) << a.agent_id;
  EXPECT_EQ(std::memcmp(a.future.data(), b.future.data(), sizeof(a.future)), 0) << a.agent_id;
  EXPECT_EQ(a.future_valid, b.future_valid);
  ASSERT_EQ(a.neighbours.size(), b.neighbours.size());
  for (std::size_t i = 0; i < a.neighbours.size(); ++i) {
    EXPECT_EQ(a.neighbours[i].id, b.neighbours[i].id);
    EXPECT_EQ(a.neighbours[i].vclass, b.neighbours[i].vclass);
    EXPECT_TRUE(same_past(a.neighbours[i].past(), b.neighbours[i].past())) << a.neighbours[i].id;
    const Future &fa = a.neighbours[i].future(), &fb = b.neighbours[i].future();
    EXPECT_EQ(std::memcmp(fa.states.data(), fb.states.data(), sizeof(fa.states)), 0) << a.neighbours[i].id;
    EXPECT_EQ(fa.valid, fb.valid) << a.neighbours[i].id;
  }
}

}  // namespace intentloop
