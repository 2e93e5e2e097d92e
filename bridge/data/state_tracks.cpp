#include "bridge/data/state_tracks.hpp"

#include <algorithm>
#include <cstring>
#include <utility>

namespace intentloop {

StateWindow window_of(const Past& past, const std::array<StateRow, kFutureSteps>& future,
                      const std::array<std::uint8_t, kFutureSteps>& future_valid) {
  StateWindow w;
  std::copy(past.states.begin(), past.states.end(), w.states.begin());
  std::copy(future.begin(), future.end(), w.states.begin() + kHistorySteps);
  std::copy(past.valid.begin(), past.valid.end(), w.valid.begin());
  std::copy(future_valid.begin(), future_valid.end(), w.valid.begin() + kHistorySteps);
  return w;
}

void split_window(const StateWindow& w, Past& past, std::array<StateRow, kFutureSteps>& future,
                  std::array<std::uint8_t, kFutureSteps>& future_valid) {
  std::copy_n(w.states.begin(), kHistorySteps, past.states.begin());
  std::copy_n(w.valid.begin(), kHistorySteps, past.valid.begin());
  std::copy_n(w.states.begin() + kHistorySteps, kFutureSteps, future.begin());
  std::copy_n(w.valid.begin() + kHistorySteps, kFutureSteps, future_valid.begin());
}

bool StateTrackBuilder::extends(const StateTrack& t, std::int64_t window_start, const StateWindow& w) {
  const auto size = static_cast<std::int64_t>(t.states.size());
  for (int i = 0; i < kWindowSteps; ++i) {
    const std::int64_t o = window_start + i - t.first_step;
    const auto k = static_cast<std::size_t>(i);
    if (o < 0) {
      if (w.valid[k]) return false;  // the past's earlier windows saw no state here
      continue;
    }
    if (o >= size) break;
    const auto j = static_cast<std::size_t>(o);
    if (t.valid[j] != w.valid[k]) return false;
    if (w.valid[k] && std::memcmp(&t.states[j], &w.states[k], sizeof(StateRow)) != 0) return false;
  }
  return true;
}

std::uint64_t StateTrackBuilder::add(const std::string& agent_id, std::int64_t step, const StateWindow& w) {
  const std::int64_t window_start = step - (kHistorySteps - 1);
  auto it = open_.find(agent_id);
  if (it != open_.end() && (it->second.states.size() >= kMaxTrackSteps || !extends(it->second, window_start, w))) {
    finish(std::move(it->second));
    open_.erase(it);
    it = open_.end();
  }
  if (it == open_.end()) {
    const auto first_valid = static_cast<int>(std::find(w.valid.begin(), w.valid.end(), 1) - w.valid.begin());
    StateTrack t;
    t.agent_id = agent_id;
    t.first_step = window_start + std::min(first_valid, kHistorySteps - 1);
    t.index = started_++;
    it = open_.emplace(agent_id, std::move(t)).first;
  }
  StateTrack& t = it->second;
  for (int i = 0; i < kWindowSteps; ++i) {
    const std::int64_t o = window_start + i - t.first_step;
    if (o < static_cast<std::int64_t>(t.states.size())) continue;
    // Steps no window covered (between two rows far apart) stay invalid.
    t.states.resize(static_cast<std::size_t>(o), StateRow{});
    t.valid.resize(static_cast<std::size_t>(o), 0);
    t.states.push_back(w.states[static_cast<std::size_t>(i)]);
    t.valid.push_back(w.valid[static_cast<std::size_t>(i)]);
  }
  return t.index;
}

void StateTrackBuilder::finish(StateTrack&& t) {
  while (!t.valid.empty() && t.valid.back() == 0) {
    t.valid.pop_back();
    t.states.pop_back();
  }
  closed_.push_back(std::move(t));
}

std::vector<StateTrack> StateTrackBuilder::close_before(std::int64_t step) {
  const std::int64_t window_start = step - (kHistorySteps - 1);
  for (auto it = open_.begin(); it != open_.end();) {
    const StateTrack& t = it->second;
    if (t.first_step + static_cast<std::int64_t>(t.states.size()) <= window_start) {
      finish(std::move(it->second));
      it = open_.erase(it);
    } else {
      ++it;
    }
  }
  return std::exchange(closed_, {});
}

std::vector<StateTrack> StateTrackBuilder::close_all() {
  for (auto& [id, t] : open_) finish(std::move(t));
  open_.clear();
  return std::exchange(closed_, {});
}

StateWindow read_window(const StateRow* states, const std::uint8_t* valid, std::int64_t first_step, std::uint32_t count,
                        std::int64_t step) {
  StateWindow w;
  const std::int64_t window_start = step - (kHistorySteps - 1);
  for (int i = 0; i < kWindowSteps; ++i) {
    const std::int64_t o = window_start + i - first_step;
    if (o < 0 || o >= static_cast<std::int64_t>(count)) continue;
    const auto k = static_cast<std::size_t>(i);
    w.valid[k] = valid[o];
    if (w.valid[k]) w.states[k] = states[o];
  }
  return w;
}

}  // namespace intentloop
