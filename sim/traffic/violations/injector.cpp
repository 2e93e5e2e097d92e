#include "sim/traffic/violations/injector.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <unordered_map>
#include <unordered_set>

#include "sim/traffic/violations/kind.hpp"

namespace intentloop {

ViolationSpec default_violation_spec(ViolationType type) {
  ViolationSpec v;
  v.type = type;
  switch (type) {
    case ViolationType::illegal_uturn:
      v.fraction = 0.03;
      break;
    case ViolationType::lane_cut:
      v.fraction = 0.03;
      v.min_speed_mps = 5.0;
      // Aggressive on purpose: the cut is meant to surprise.
      v.limits.max_lateral_accel_mps2 = 5.0;
      v.limits.max_yaw_rate_rad_s = 0.6;
      break;
    case ViolationType::offroad:
      v.per_hour = 30.0;
      v.limits.max_decel_mps2 = 3.0;
      break;
    case ViolationType::speeding:
      v.fraction = 0.05;
      v.min_speed_mps = 5.0;
      v.limits.max_accel_mps2 = 3.5;
      break;
    case ViolationType::red_light:
      v.fraction = 0.05;
      v.min_speed_mps = 5.0;
      break;
    case ViolationType::none:
      break;
  }
  return v;
}

namespace {

using namespace violations;

// A per-vehicle draw that depends only on the seed, the type and the id, so it
// does not change when other vehicles come and go.
double uniform_of(std::uint64_t seed, ViolationType type, const std::string& id, std::uint64_t salt = 0) {
  std::uint64_t h = 1469598103934665603ULL;  // FNV-1a
  for (unsigned char c : id) h = (h ^ c) * 1099511628211ULL;
  h = splitmix64(h ^ splitmix64(seed * 8 + static_cast<std::uint64_t>(type)) ^ splitmix64(salt + 0x51ed));
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

std::unique_ptr<Kind> make_kind(ViolationType type, const Road& road) {
  switch (type) {
    case ViolationType::illegal_uturn: return make_illegal_uturn(road);
    case ViolationType::lane_cut: return make_lane_cut(road);
    case ViolationType::offroad: return make_offroad(road);
    case ViolationType::speeding: return make_speeding(road);
    case ViolationType::red_light: return make_red_light(road);
    case ViolationType::none: break;
  }
  throw std::invalid_argument("no violation type to inject");
}

}  // namespace

struct ViolationInjector::Impl {
  const ViolationsSpec& spec;
  std::uint64_t seed;
  Road road;
  std::vector<std::unique_ptr<Kind>> kinds;  // per spec
  RecordBook book;
  std::map<std::string, std::unique_ptr<Running>> active;  // ordered: commands go out in a fixed order
  std::unordered_set<std::string> done;                   // at most one violation per vehicle
  std::vector<double> next_event_s;                       // per spec; per_hour types only
  std::vector<std::uint64_t> events_drawn;
  std::map<ViolationType, std::unique_ptr<Kind>> aimed_kinds;  // for start_aimed, made when first asked

  Impl(const ViolationsSpec& s, const SumoNet& net, std::uint64_t sd, double step_s) : spec(s), seed(sd), road(net, step_s) {
    next_event_s.assign(spec.types.size(), std::numeric_limits<double>::infinity());
    events_drawn.assign(spec.types.size(), 0);
    for (std::size_t i = 0; i < spec.types.size(); ++i) {
      kinds.push_back(make_kind(spec.types[i].type, road));
      if (spec.types[i].per_hour > 0.0) next_event_s[i] = spec.types[i].after_s + exponential_gap_s(i);
    }
  }

  // Gaps of a Poisson process, from the seed alone.
  double exponential_gap_s(std::size_t i) {
    const double u = uniform_of(seed, spec.types[i].type, "#poisson", events_drawn[i]++);
    return -std::log1p(-u) * 3600.0 / spec.types[i].per_hour;
  }

  bool eligible_road(const ViolationSpec& v, const AgentState& a, const Where& w) const {
    const Lane& lane = road.graph().lane(w.lane);
    const auto* lanes = road.edge_lanes(lane.edge_id);
    const int count = lanes == nullptr ? 0 : static_cast<int>(lanes->size());
    return count >= v.min_lanes && lane.speed_limit_mps >= v.min_speed_limit_mps &&
           lane.speed_limit_mps <= v.max_speed_limit_mps && a.speed_mps >= v.min_speed_mps;
  }

  // A scripted path starts along the lane, within half a degree of it (the
  // path's heading is the lane's, so a larger step would jolt the yaw rate; the
  // bridge's body settles onto a lane's direction over a few metres after a
  // turn, bridge/sumo/body_follower.hpp): not while
  // the vehicle still turns out of a junction or changes lanes its own way. Nor
  // in the middle of one of SUMO's continuous lane changes: moving a vehicle
  // whose manoeuvre is under way leaves SUMO's lane changer holding the lanes
  // it left (MSLaneChanger::continueChange).
  bool may_script(const AgentState& a, const Where& w, SumoSession& session) const {
    const double off_lane_rad = std::abs(angle_difference_rad(a.heading_rad, road.graph().node(w.node).heading_rad));
    if (off_lane_rad > 0.5 * std::numbers::pi / 180.0 || std::abs(w.lateral_m) > 0.5) return false;
    return std::abs(session.lateral_lane_offset_m(a.id)) <= 0.05;
  }

  bool try_start(std::size_t i, const AgentState& a, const Frame& frame, SumoSession& session) {
    const ViolationSpec& v = spec.types[i];
    const auto w = road.where_is(a);
    if (!w || !eligible_road(v, a, *w)) return false;
    if (kinds[i]->scripted() && !may_script(a, *w, session)) return false;
    std::unique_ptr<Running> run = kinds[i]->try_start(v, a, *w, frame, session, book);
    if (!run) return false;
    done.insert(a.id);
    active[a.id] = std::move(run);
    return true;
  }

  void advance_running(const Frame& frame, SumoSession& session) {
    std::unordered_map<std::string_view, const AgentState*> present;
    present.reserve(frame.agents.size());
    for (const AgentState& a : frame.agents) present.emplace(a.id, &a);
    for (auto it = active.begin(); it != active.end();) {
      const auto found = present.find(it->first);
      bool running = false;
      if (found == present.end()) book.end(it->second->record(), frame.time_s);  // the vehicle left the simulation
      else running = it->second->advance(*found->second, frame, session, book);
      if (running) ++it;
      else it = active.erase(it);
    }
  }

  void start_new(std::size_t i, const Frame& frame, SumoSession& session) {
    const ViolationSpec& v = spec.types[i];
    const double t = frame.time_s;
    if (t < v.after_s) return;
    if (v.fraction > 0.0) {
      for (const AgentState& a : frame.agents) {
        if (a.agent_class != AgentClass::vehicle || done.contains(a.id)) continue;
        if (uniform_of(seed, v.type, a.id) >= v.fraction) continue;
        try_start(i, a, frame, session);
      }
    } else if (v.per_hour > 0.0 && t >= next_event_s[i]) {
      // The event goes to the first eligible vehicle in a seeded order.
      std::vector<std::pair<double, const AgentState*>> order;
      for (const AgentState& a : frame.agents) {
        if (a.agent_class == AgentClass::vehicle && !done.contains(a.id)) {
          order.push_back({uniform_of(seed, v.type, a.id, events_drawn[i]), &a});
        }
      }
      std::sort(order.begin(), order.end(),
                [](const auto& x, const auto& y) { return x.first < y.first || (x.first == y.first && x.second->id < y.second->id); });
      for (const auto& [u, a] : order) {
        if (try_start(i, *a, frame, session)) {
          next_event_s[i] = t + exponential_gap_s(i);
          break;
        }
      }
    }
  }
};

ViolationInjector::ViolationInjector(const ViolationsSpec& spec, const SumoNet& net, std::uint64_t seed, double step_length_s)
    : impl_(std::make_unique<Impl>(spec, net, seed, step_length_s)) {}
ViolationInjector::~ViolationInjector() = default;

void ViolationInjector::act(const Frame& frame, SumoSession& session) {
  impl_->advance_running(frame, session);
  for (std::size_t i = 0; i < impl_->spec.types.size(); ++i) impl_->start_new(i, frame, session);
}

void ViolationInjector::spare(const std::string& agent) { impl_->done.insert(agent); }

bool ViolationInjector::start_aimed(ViolationType type, const std::string& agent, const std::string& target, const Frame& frame,
                                    SumoSession& session) {
  Impl& m = *impl_;
  if (m.active.contains(agent)) return false;
  const auto a = std::find_if(frame.agents.begin(), frame.agents.end(), [&](const AgentState& s) { return s.id == agent; });
  if (a == frame.agents.end()) return false;
  ViolationSpec v = default_violation_spec(type);
  for (const ViolationSpec& s : m.spec.types) {
    if (s.type == type) v = s;
  }
  if (type == ViolationType::lane_cut) {
    v.target = LaneCutTarget::same_direction;
    v.lanes = 1;
  }
  auto& kind = m.aimed_kinds[type];
  if (!kind) kind = make_kind(type, m.road);
  const auto w = m.road.where_is(*a);
  if (!w || (kind->scripted() && !m.may_script(*a, *w, session))) return false;
  m.road.aim_at(target);
  std::unique_ptr<Running> run = kind->try_start(v, *a, *w, frame, session, m.book);
  m.road.aim_at("");
  if (!run) return false;
  m.done.insert(agent);
  m.active[agent] = std::move(run);
  return true;
}

void ViolationInjector::finish(double time_s) {
  for (auto& [id, run] : impl_->active) impl_->book.end(run->record(), time_s);
  impl_->active.clear();
}

const std::vector<ViolationRecord>& ViolationInjector::records() const { return impl_->book.records(); }

ViolationLabel ViolationInjector::label(const std::string& agent, double time_s, double horizon_s) const {
  return impl_->book.label(agent, time_s, horizon_s, impl_->road.step_s());
}

std::vector<AgentViolationLabel> ViolationInjector::labels(double time_s, double horizon_s) const {
  return impl_->book.labels(time_s, horizon_s, impl_->road.step_s());
}

std::size_t ViolationInjector::red_light_misses() const { return impl_->book.red_light_misses; }

bool ViolationInjector::scripts(const std::string& agent) const {
  const auto it = impl_->active.find(agent);
  return it != impl_->active.end() && it->second->scripted();
}

}  // namespace intentloop
