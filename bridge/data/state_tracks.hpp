#pragma once
// Each agent's states stored once (dataset schema 6, bridge/data/DATASET.md).
//
// An /agents row at step t covers the window t - 1.0 s … t + 8.0 s: 11
// history and 80 future steps. Rows of the same agent 1 s apart share 80 of
// those 91 steps, so storing every window whole repeated each state about 9
// times, and deflating those copies was most of what recording cost. Instead a
// row names a past: one agent's states at consecutive steps, each stored once
// in /states. The builder folds the windows of successive rows into tracks and
// starts a new past wherever a window disagrees with the one it would extend
// (after a SUMO teleport, whose window cut must survive), so that every row's
// window reads back exactly as it was written.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "bridge/data/sample_cutter.hpp"

namespace intentloop {

inline constexpr int kWindowSteps = kHistorySteps + kFutureSteps;  ///< t - 1.0 s … t + 8.0 s

/// A row's window: index 0 is t - 1.0 s, kHistorySteps - 1 is t.
struct StateWindow {
  std::array<StateRow, kWindowSteps> states{};
  std::array<std::uint8_t, kWindowSteps> valid{};
};

StateWindow window_of(const Past& past, const std::array<StateRow, kFutureSteps>& future,
                      const std::array<std::uint8_t, kFutureSteps>& future_valid);
void split_window(const StateWindow& w, Past& past, std::array<StateRow, kFutureSteps>& future,
                  std::array<std::uint8_t, kFutureSteps>& future_valid);

/// One agent's states at consecutive steps, from first_step on (gaps invalid).
struct StateTrack {
  std::string agent_id;
  std::int64_t first_step = 0;       ///< Steps since the run's start of states[0].
  std::vector<StateRow> states;      ///< Zeros where invalid.
  std::vector<std::uint8_t> valid;
  std::uint64_t index = 0;           ///< Row in /tracks (the order tracks were started).
};

/// A past that has grown this long is ended at its next row, which starts a
/// new one (repeating the 81 steps they share): so a long-lived agent's states
/// are written as the recording goes rather than all at its end.
inline constexpr std::size_t kMaxTrackSteps = 600;

/// Folds rows' windows into tracks, for one run at a time, rows in step order.
class StateTrackBuilder {
 public:
  /// The past (its /tracks row) that now holds the window of `agent_id`'s row
  /// at `step`.
  std::uint64_t add(const std::string& agent_id, std::int64_t step, const StateWindow& window);
  /// Tracks no row at `step` or later can extend, finished (trailing invalid
  /// steps dropped), in the order they were closed.
  std::vector<StateTrack> close_before(std::int64_t step);
  /// Every past, finished: at the end of a run.
  std::vector<StateTrack> close_all();
  /// Tracks started so far, across runs.
  std::uint64_t started() const { return started_; }

 private:
  static bool extends(const StateTrack& t, std::int64_t window_start, const StateWindow& w);
  void finish(StateTrack&& t);

  std::map<std::string, StateTrack> open_;  // by agent id: closing order is deterministic
  std::vector<StateTrack> closed_;
  std::uint64_t started_ = 0;
};

/// The window of a row at `step` in a past starting at `first_step` with
/// `count` states from `states` / `valid` (pointers to the past's first).
StateWindow read_window(const StateRow* states, const std::uint8_t* valid, std::int64_t first_step, std::uint32_t count,
                        std::int64_t step);

}  // namespace intentloop
