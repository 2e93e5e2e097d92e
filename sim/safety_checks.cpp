#include "sim/safety_checks.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "bridge/motion_metrics.hpp"

namespace intentloop {

const char* to_string(SafetyEventType type) { return type == SafetyEventType::collision ? "collision" : "offroad"; }

std::vector<SafetyEvent> check_safety(const Frame& frame, const LaneGraph& graph, const SafetyParams& params) {
  std::vector<SafetyEvent> events;
  const auto& agents = frame.agents;
  // Uniform grid on box centres, cells as wide as the largest box diagonal: boxes
  // that touch have centres at most that far apart, so in neighbouring cells.
  double kCell = 5.0;
  for (const AgentState& a : agents) kCell = std::max(kCell, std::hypot(a.length_m, a.width_m));
  auto key = [](long cx, long cy) { return (static_cast<std::int64_t>(cx) << 32) ^ static_cast<std::uint32_t>(cy); };
  std::unordered_map<std::int64_t, std::vector<std::size_t>> cells;
  cells.reserve(agents.size());
  for (std::size_t i = 0; i < agents.size(); ++i) {
    cells[key(std::lround(std::floor(agents[i].centre_m.x() / kCell)), std::lround(std::floor(agents[i].centre_m.y() / kCell)))]
        .push_back(i);
  }
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const AgentState& a = agents[i];
    const long cx = std::lround(std::floor(a.centre_m.x() / kCell)), cy = std::lround(std::floor(a.centre_m.y() / kCell));
    for (long dx = -1; dx <= 1; ++dx) {
      for (long dy = -1; dy <= 1; ++dy) {
        const auto it = cells.find(key(cx + dx, cy + dy));
        if (it == cells.end()) continue;
        for (std::size_t j : it->second) {
          if (j <= i) continue;  // each pair once (agents are sorted by id, so agent < other)
          const AgentState& b = agents[j];
          if (!params.pedestrian_pairs && a.agent_class == AgentClass::pedestrian && b.agent_class == AgentClass::pedestrian) continue;
          if (boxes_overlap(a.centre_m, a.heading_rad, a.length_m, a.width_m, b.centre_m, b.heading_rad, b.length_m, b.width_m)) {
            events.push_back({frame.time_s, SafetyEventType::collision, a.id, b.id});
          }
        }
      }
    }
    // Off-road for its own vClass: a car on a bus-only lane is off its drivable area.
    if (const VClass v = vclass_of_agent(a.vclass); a.agent_class == AgentClass::vehicle && is_motor(v) && !graph.is_drivable(a.centre_m, v)) {
      events.push_back({frame.time_s, SafetyEventType::offroad, a.id, ""});
    }
  }
  std::sort(events.begin(), events.end(), [](const SafetyEvent& x, const SafetyEvent& y) {
    return std::tie(x.type, x.agent, x.other) < std::tie(y.type, y.agent, y.other);
  });
  return events;
}

}  // namespace intentloop
