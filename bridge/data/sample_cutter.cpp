#include "bridge/data/sample_cutter.hpp"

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

SampleSchedule::SampleSchedule(const SampleCutterParams& params)
    : step_length_s_(params.step_length_s), end_s_(params.end_s) {
  if (!(step_length_s_ > 0.0)) throw std::invalid_argument("SampleCutter: step length must be positive");
  every_steps_ = std::max<std::int64_t>(1, std::llround(params.sample_every_s / step_length_s_));
  warmup_steps_ = std::llround(params.warmup_s / step_length_s_);
}

bool SampleSchedule::is_sample_step(std::int64_t step) const {
  return step >= warmup_steps_ && (step - warmup_steps_) % every_steps_ == 0 &&
         static_cast<double>(step + kFutureSteps) * step_length_s_ <= end_s_ + 1e-9;
}

SampleCutter::SampleCutter(SampleCutterParams params) : params_(params), schedule_(params) {}

const SampleCutter::Entry* SampleCutter::at(const AgentLog& t, std::int64_t step) {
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

namespace {

// Visits the entries of `entries` at steps `first`, `first + 1`, … `first +
// count - 1` in `segment`, with their offset from `first`, in one walk (steps
// only grow along the entries, and are consecutive but for gaps).
template <class Entries, class Visit>
void visit_steps(const Entries& entries, std::int64_t first, int count, std::uint32_t segment, Visit&& visit) {
  auto it = std::lower_bound(entries.begin(), entries.end(), first, [](const auto& e, std::int64_t s) { return e.step < s; });
  for (; it != entries.end() && it->step < first + count; ++it) {
    if (it->segment == segment) visit(static_cast<std::size_t>(it->step - first), it->row);
  }
}

}  // namespace

Past SampleCutter::past_of(const AgentLog& t, const Entry& now) {
  Past past;
  visit_steps(t.entries, now.step - (kHistorySteps - 1), kHistorySteps, now.segment, [&](std::size_t i, const StateRow& row) {
    past.states[i] = row;
    past.valid[i] = 1;
  });
  return past;
}

Future SampleCutter::future_of(const AgentLog& t, const Entry& now) {
  Future f;
  visit_steps(t.entries, now.step + 1, kFutureSteps, now.segment, [&](std::size_t i, const StateRow& row) {
    f.states[i] = row;
    f.valid[i] = 1;
  });
  return f;
}

void SampleCutter::push(const Frame& frame) {
  if (frame.step <= last_step_) {
    throw std::invalid_argument("SampleCutter: frame step " + std::to_string(frame.step) + " after step " +
                                std::to_string(last_step_));
  }
  last_step_ = frame.step;
  // Agents come sorted by id, as the tracks are: one walk finds them all.
  auto walk = logs_.begin();
  for (const AgentState& a : frame.agents) {
    check_finite(a, frame.time_s);
    while (walk != logs_.end() && walk->first < a.id) ++walk;
    if (walk == logs_.end() || walk->first != a.id) walk = logs_.try_emplace(walk, a.id);
    AgentLog& t = walk->second;
    t.agent_class = a.agent_class;
    if (t.vclass != a.vclass) t.vclass = a.vclass;  // compared first: assigning every step would copy
    if (a.teleported && !t.entries.empty()) ++t.segment;
    t.entries.push_back({frame.step, row_of(a), a.lane_id, t.segment});
  }
  // Keep just what a sample still needs: its history and its whole future.
  const std::int64_t horizon = kHistorySteps + kFutureSteps + 1;
  for (auto it = logs_.begin(); it != logs_.end();) {
    auto& entries = it->second.entries;
    while (!entries.empty() && entries.front().step < frame.step - horizon) entries.pop_front();
    if (entries.empty()) it = logs_.erase(it);
    else ++it;
  }

  if (schedule_.completes_samples(frame.step)) {
    std::vector<Sample> now = samples_at(frame.step - kFutureSteps);
    if (ready_.empty()) ready_ = std::move(now);  // a Sample is kilobytes: not moved one by one
    else ready_.insert(ready_.end(), std::make_move_iterator(now.begin()), std::make_move_iterator(now.end()));
  }
}

std::vector<Sample> SampleCutter::take_ready() { return std::exchange(ready_, {}); }

std::vector<Sample> SampleCutter::samples_at(std::int64_t step) const {
  // Everyone present at `step`, with their history computed once: each is both
  // a candidate target and a neighbour of the others.
  struct Present {
    const std::string* id;
    const AgentLog* log;
    const Entry* now;
    std::shared_ptr<Neighbour::States> states;
    bool full;
  };
  std::vector<Present> present;
  present.reserve(logs_.size());
  for (const auto& [id, t] : logs_) {  // std::map: sorted by id
    const Entry* now = at(t, step);
    if (now == nullptr) continue;
    auto states = std::make_shared<Neighbour::States>();
    states->past = past_of(t, *now);
    states->future = future_of(t, *now);
    const auto& valid = states->past.valid;
    const bool full = std::find(valid.begin(), valid.end(), 0) == valid.end();
    present.push_back({&id, &t, now, std::move(states), full});
  }
  std::vector<Sample> out;
  out.reserve(static_cast<std::size_t>(std::count_if(present.begin(), present.end(), [](const Present& p) { return p.full; })));
  const double radius_sq = params_.neighbour_radius_m * params_.neighbour_radius_m;
  for (const Present& p : present) {
    if (!p.full) continue;
    Sample& s = out.emplace_back();
    s.agent_id = *p.id;
    s.agent_class = p.log->agent_class;
    s.vclass = p.log->vclass;
    s.time_s = schedule_.time_s(step);
    s.seed = params_.seed;
    s.lane_id = p.now->lane_id;
    s.past = p.states->past;
    s.future = p.states->future.states;
    s.future_valid = p.states->future.valid;
    for (const Present& o : present) {
      if (&o == &p) continue;
      const double dx = o.now->row.x_m - p.now->row.x_m, dy = o.now->row.y_m - p.now->row.y_m;
      if (dx * dx + dy * dy > radius_sq) continue;
      s.neighbours.push_back({*o.id, o.log->agent_class, o.log->vclass, o.states});
    }
  }
  return out;
}

}  // namespace intentloop
