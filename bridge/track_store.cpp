#include "bridge/track_store.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace intentloop {
namespace {

StateRow row_of(const AgentState& a) {
  return {static_cast<float>(a.centre_m.x()), static_cast<float>(a.centre_m.y()), static_cast<float>(a.heading_rad),
          static_cast<float>(a.velocity_mps.x()), static_cast<float>(a.velocity_mps.y()), static_cast<float>(a.speed_mps),
          static_cast<float>(a.accel_mps2), static_cast<float>(a.length_m), static_cast<float>(a.width_m)};
}

void check_finite(const AgentState& a, double time_s) {
  const double values[] = {a.centre_m.x(), a.centre_m.y(), a.heading_rad, a.speed_mps, a.accel_mps2, a.length_m, a.width_m};
  const char* names[] = {"x", "y", "heading", "speed", "acceleration", "length", "width"};
  for (std::size_t i = 0; i < std::size(values); ++i) {
    if (!std::isfinite(values[i])) {
      throw std::invalid_argument("agent '" + a.id + "' at t = " + std::to_string(time_s) + " s has a non-finite " +
                                  names[i]);
    }
  }
}

}  // namespace

TrackStore::TrackStore(TrackStoreParams params) : params_(params) {
  if (!(params_.step_length_s > 0.0)) throw std::invalid_argument("TrackStore: step length must be positive");
  every_steps_ = std::max<std::int64_t>(1, std::llround(params_.sample_every_s / params_.step_length_s));
  warmup_steps_ = std::llround(params_.warmup_s / params_.step_length_s);
}

const TrackStore::Entry* TrackStore::at(const AgentTrack& t, std::int64_t step) {
  // Entries are almost always consecutive steps: try the direct index first.
  if (!t.entries.empty()) {
    const std::int64_t guess = step - t.entries.front().step;
    if (guess >= 0 && guess < static_cast<std::int64_t>(t.entries.size())) {
      const Entry& e = t.entries[static_cast<std::size_t>(guess)];
      if (e.step == step) return &e;
    }
  }
  const auto it = std::lower_bound(t.entries.begin(), t.entries.end(), step,
                                   [](const Entry& e, std::int64_t s) { return e.step < s; });
  return it != t.entries.end() && it->step == step ? &*it : nullptr;
}

Track TrackStore::history_of(const AgentTrack& t, const Entry& now) {
  Track track;
  for (int i = 0; i < kHistorySteps; ++i) {
    const Entry* e = at(t, now.step - (kHistorySteps - 1) + i);
    if (e != nullptr && e->segment == now.segment) {
      track.history[static_cast<std::size_t>(i)] = e->row;
      track.history_valid[static_cast<std::size_t>(i)] = 1;
    }
  }
  return track;
}

Future TrackStore::future_of(const AgentTrack& t, const Entry& now) {
  Future f;
  for (int i = 0; i < kFutureSteps; ++i) {
    const Entry* e = at(t, now.step + 1 + i);
    if (e != nullptr && e->segment == now.segment) {
      f.states[static_cast<std::size_t>(i)] = e->row;
      f.valid[static_cast<std::size_t>(i)] = 1;
    }
  }
  return f;
}

void TrackStore::push(const Frame& frame) {
  if (frame.step <= last_step_) {
    throw std::invalid_argument("TrackStore: frame step " + std::to_string(frame.step) + " after step " +
                                std::to_string(last_step_));
  }
  last_step_ = frame.step;
  for (const AgentState& a : frame.agents) {
    check_finite(a, frame.time_s);
    AgentTrack& t = tracks_[a.id];
    t.agent_class = a.agent_class;
    if (t.vclass != a.vclass) t.vclass = a.vclass;  // compared first: assigning every step would copy
    if (a.teleported && !t.entries.empty()) ++t.segment;
    t.entries.push_back({frame.step, row_of(a), a.lane_id, t.segment});
  }
  // Keep just what a sample still needs: its history and its whole future.
  const std::int64_t horizon = kHistorySteps + kFutureSteps + 1;
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    auto& entries = it->second.entries;
    while (!entries.empty() && entries.front().step < frame.step - horizon) entries.pop_front();
    if (entries.empty()) it = tracks_.erase(it);
    else ++it;
  }

  const std::int64_t sample_step = frame.step - kFutureSteps;
  if (is_sample_step(sample_step)) {
    std::vector<Sample> now = samples_at(sample_step);
    ready_.insert(ready_.end(), std::make_move_iterator(now.begin()), std::make_move_iterator(now.end()));
  }
}

bool TrackStore::is_sample_step(std::int64_t step) const {
  return step >= warmup_steps_ && (step - warmup_steps_) % every_steps_ == 0 &&
         static_cast<double>(step + kFutureSteps) * params_.step_length_s <= params_.end_s + 1e-9;
}

std::vector<Sample> TrackStore::take_ready() { return std::exchange(ready_, {}); }

std::vector<Sample> TrackStore::samples_at(std::int64_t step) const {
  // Everyone present at `step`, with their history computed once: each is both
  // a candidate target and a neighbour of the others.
  struct Present {
    const std::string* id;
    const AgentTrack* track;
    const Entry* now;
    std::shared_ptr<NeighbourTrack::States> states;
    bool full;
  };
  std::vector<Present> present;
  present.reserve(tracks_.size());
  for (const auto& [id, t] : tracks_) {  // std::map: sorted by id
    const Entry* now = at(t, step);
    if (now == nullptr) continue;
    auto states = std::make_shared<NeighbourTrack::States>();
    states->track = history_of(t, *now);
    states->future = future_of(t, *now);
    const auto& valid = states->track.history_valid;
    const bool full = std::find(valid.begin(), valid.end(), 0) == valid.end();
    present.push_back({&id, &t, now, std::move(states), full});
  }
  std::vector<Sample> out;
  const double radius_sq = params_.neighbour_radius_m * params_.neighbour_radius_m;
  for (const Present& p : present) {
    if (!p.full) continue;
    Sample s;
    s.agent_id = *p.id;
    s.agent_class = p.track->agent_class;
    s.vclass = p.track->vclass;
    s.time_s = static_cast<double>(step) * params_.step_length_s;
    s.seed = params_.seed;
    s.lane_id = p.now->lane_id;
    s.track = p.states->track;
    s.future = p.states->future.states;
    s.future_valid = p.states->future.valid;
    for (const Present& o : present) {
      if (&o == &p) continue;
      const double dx = o.now->row.x_m - p.now->row.x_m, dy = o.now->row.y_m - p.now->row.y_m;
      if (dx * dx + dy * dy > radius_sq) continue;
      s.neighbours.push_back({*o.id, o.track->agent_class, o.track->vclass, o.states});
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace intentloop
