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

TEST(StateTracks, EveryWindowReadsBackAndEachStateIsStoredOnce) {
  // One agent over steps 0-200: absent at 95-105 (a gap: one track goes on
  // across it), teleported at 150 (windows before it end there, after it start
  // there: two tracks). A row every 10 steps where it is present.
  auto present = [](std::int64_t x) { return x >= 0 && x <= 200 && (x < 95 || x > 105); };
  auto segment = [](std::int64_t x) { return x >= 150 ? 1 : 0; };
  auto state = [&](std::int64_t x) { return StateRow{static_cast<float>(x), static_cast<float>(segment(x)), 0, 0, 0, 0, 0, 4.5f, 1.8f}; };
  StateTrackBuilder builder;
  std::vector<std::pair<std::int64_t, StateWindow>> rows;
  std::vector<std::uint64_t> row_tracks;
  std::vector<StateTrack> closed;
  for (std::int64_t t = 10; t <= 200; t += 10) {
    if (!present(t)) continue;
    StateWindow w;
    for (int i = 0; i < kWindowSteps; ++i) {
      const std::int64_t x = t - (kHistorySteps - 1) + i;
      if (!present(x) || segment(x) != segment(t)) continue;
      w.valid[static_cast<std::size_t>(i)] = 1;
      w.states[static_cast<std::size_t>(i)] = state(x);
    }
    rows.emplace_back(t, w);
    row_tracks.push_back(builder.add("a", t, w));
    for (StateTrack& done : builder.close_before(t)) closed.push_back(std::move(done));
  }
  for (StateTrack& done : builder.close_all()) closed.push_back(std::move(done));
  ASSERT_EQ(closed.size(), 2u) << "the gap keeps one track, the teleport starts another";
  std::size_t stored = 0;
  for (const StateTrack& track : closed) {
    for (std::uint8_t v : track.valid) stored += v;
    EXPECT_EQ(track.valid.back(), 1) << "no trailing invalid states";
  }
  EXPECT_EQ(stored, 201u - 11u) << "every present step once";
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const auto& track = *std::find_if(closed.begin(), closed.end(), [&](const StateTrack& c) { return c.index == row_tracks[r]; });
    const StateWindow back = read_window(track.states.data(), track.valid.data(), track.first_step,
                                         static_cast<std::uint32_t>(track.states.size()), rows[r].first);
    EXPECT_EQ(back.valid, rows[r].second.valid) << "row at step " << rows[r].first;
    EXPECT_EQ(std::memcmp(back.states.data(), rows[r].second.states.data(), sizeof(back.states)), 0) << "row at step " << rows[r].first;
  }
}

TEST(StateTracks, ALongLivedAgentIsWrittenAsItGoesAndStillReadsBack) {
  // Present for 300 s: its track is ended every kMaxTrackSteps, so it is not
  // all held until the end, and each row's window still reads back whole.
  StateTrackBuilder builder;
  std::vector<StateTrack> closed;
  std::vector<std::pair<std::int64_t, std::uint64_t>> rows;
  std::size_t closed_before_the_end = 0;
  for (std::int64_t t = 10; t + kFutureSteps <= 3000; t += 10) {
    StateWindow w;
    for (int i = 0; i < kWindowSteps; ++i) {
      w.valid[static_cast<std::size_t>(i)] = 1;
      w.states[static_cast<std::size_t>(i)].x_m = static_cast<float>(t - (kHistorySteps - 1) + i);
    }
    rows.emplace_back(t, builder.add("a", t, w));
    for (StateTrack& done : builder.close_before(t)) closed.push_back(std::move(done));
    closed_before_the_end = closed.size();
  }
  for (StateTrack& done : builder.close_all()) closed.push_back(std::move(done));
  EXPECT_GE(closed_before_the_end, 3u);
  for (const StateTrack& track : closed) EXPECT_LE(track.states.size(), kMaxTrackSteps + kWindowSteps);
  for (const auto& [t, index] : rows) {
    const auto& track = *std::find_if(closed.begin(), closed.end(), [&](const StateTrack& c) { return c.index == index; });
    const StateWindow back = read_window(track.states.data(), track.valid.data(), track.first_step,
                                         static_cast<std::uint32_t>(track.states.size()), t);
    for (int i = 0; i < kWindowSteps; ++i) {
      ASSERT_EQ(back.valid[static_cast<std::size_t>(i)], 1) << "row at " << t << " step " << i;
      ASSERT_EQ(back.states[static_cast<std::size_t>(i)].x_m, static_cast<float>(t - (kHistorySteps - 1) + i));
    }
  }
}
}  // namespace
}  // namespace intentloop
