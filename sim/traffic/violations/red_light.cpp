// Red light: the first vehicle in line ahead of a red light that will still be
// red when it arrives ignores signals (SUMO speed mode 7) until past the junction.

#include <algorithm>
#include <cmath>

#include "sim/traffic/violations/kind.hpp"

namespace intentloop::violations {
namespace {

constexpr int kDefaultSpeedMode = 31;
// Bits 0-2 and 5: keep to the leader and the vehicle's acceleration limits, but
// ignore red lights and right of way, also against foes already inside the
// junction (bit 5 set: disregarded). A runner that still yielded to those
// stopped inside the junction, its nose in a crossing lane, waiting for the
// vehicle it had cut off, while that one waited for it: a deadlock SUMO's
// rules made, not the violation.
constexpr int kIgnoreSignalsSpeedMode = 7 | 32;

std::string edge_of(const std::string& lane_id) { return lane_id.substr(0, lane_id.rfind('_')); }

class RedLightRun final : public Running {
 public:
  RedLightRun(std::size_t record, std::string traffic_light, int link_index, std::string start_edge, double end_at_s)
      : Running(record), traffic_light_(std::move(traffic_light)), link_index_(link_index), start_edge_(std::move(start_edge)),
        end_at_s_(end_at_s) {}

  bool advance(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) override {
    const double t = frame.time_s;
    const bool internal = !agent.lane_id.empty() && agent.lane_id.front() == ':';
    if (internal && !entered_) {
      entered_ = true;
      if (red_now(frame)) book.open_phase(record(), ViolationPhase::red_entry, t);
      else ++book.red_light_misses;
    }
    const bool past = !internal && !agent.lane_id.empty() && edge_of(agent.lane_id) != start_edge_;
    if (!past && t < end_at_s_) return true;
    book.close_phase(record(), t);
    if (!entered_) ++book.red_light_misses;
    session.set_speed_mode(agent.id, kDefaultSpeedMode);
    book.at(record()).end_s = t;
    return false;
  }

 private:
  bool red_now(const Frame& frame) const { return link_state(frame.signals, traffic_light_, link_index_) == 'r'; }
  std::string traffic_light_;
  int link_index_;
  std::string start_edge_;
  double end_at_s_;
  bool entered_ = false;
};

class RedLight final : public Kind {
 public:
  explicit RedLight(const Road& road) : road_(road) {}
  bool scripted() const override { return false; }

  std::unique_ptr<Running> try_start(const ViolationSpec& v, const AgentState& a, const Where& w, const Frame& frame,
                                     SumoSession& session, RecordBook& book) const override {
    const double t = frame.time_s;
    const auto signals = session.next_signals(a.id);
    if (signals.empty()) return nullptr;
    const NextSignal& next = signals.front();
    if (next.state != 'r' || next.distance_m > v.max_distance_m || next.distance_m < std::max(3.0, 0.5 * a.speed_mps)) return nullptr;
    // The first in line: a queue ahead would stop it anyway.
    if (const auto leader = session.leader(a.id, next.distance_m + 5.0); leader && leader->gap_m < next.distance_m) return nullptr;
    // Still red when it gets there.
    const double arrival_s = next.distance_m / std::max(a.speed_mps, 1.0);
    if (session.next_switch_s(next.traffic_light) - t < arrival_s + 1.0) return nullptr;
    session.set_speed_mode(a.id, kIgnoreSignalsSpeedMode);
    const std::size_t record = book.add(a.id, ViolationType::red_light, t, next.traffic_light + " link " + std::to_string(next.link_index) +
                                                                            ", red, " + fmt3(next.distance_m) + " m ahead");
    return std::make_unique<RedLightRun>(record, next.traffic_light, next.link_index, road_.graph().lane(w.lane).edge_id, t + 30.0);
  }

 private:
  const Road& road_;
};

}  // namespace

std::unique_ptr<Kind> make_red_light(const Road& road) { return std::make_unique<RedLight>(road); }

}  // namespace intentloop::violations
