#include "sim/record/safety_checks.hpp"

#include <algorithm>
#include <cmath>

#include "bridge/metrics/motion_metrics.hpp"

namespace intentloop {

const char* to_string(SafetyEventType type) { return type == SafetyEventType::collision ? "collision" : "offroad"; }

std::vector<SafetyEvent> check_safety(const Frame& frame, const LaneGraph& graph, const SafetyParams& params) {
  std::vector<SafetyEvent> events;
  const auto& agents = frame.agents;
  // Uniform grid on box centres, cells as wide as the largest box diagonal: boxes
  // that touch have centres at most that far apart, so in neighbouring cells.
  double kCell = 5.0;
  for (const AgentState& a : agents) kCell = std::max(kCell, std::hypot(a.length_m, a.width_m));
  // Ordered by column, then row: a column's three neighbouring cells are one key range.
  auto key = [](long cx, long cy) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(cx) ^ 0x80000000u) << 32) |
           (static_cast<std::uint32_t>(cy) ^ 0x80000000u);
  };
  auto cell_of = [&](const AgentState& a) {
    return std::pair{std::lround(std::floor(a.centre_m.x() / kCell)), std::lround(std::floor(a.centre_m.y() / kCell))};
  };
  // (cell, agent) sorted by cell: a cell's agents are one range. Reused: this
  // runs every step.
  thread_local std::vector<std::pair<std::uint64_t, std::size_t>> cells;
  cells.clear();
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const auto [cx, cy] = cell_of(agents[i]);
    cells.emplace_back(key(cx, cy), i);
  }
  std::sort(cells.begin(), cells.end());
  for (std::size_t i = 0; i < agents.size(); ++i) {
    const AgentState& a = agents[i];
    const auto [cx, cy] = cell_of(a);
    for (long dx = -1; dx <= 1; ++dx) {
      const std::uint64_t last = key(cx + dx, cy + 1);
      auto it = std::lower_bound(cells.begin(), cells.end(), std::pair{key(cx + dx, cy - 1), std::size_t{0}});
      for (; it != cells.end() && it->first <= last; ++it) {
        const std::size_t j = it->second;
        if (j <= i) continue;  // each pair once (agents are sorted by id, so agent < other)
        const AgentState& b = agents[j];
        if (!params.pedestrian_pairs && a.agent_class == AgentClass::pedestrian && b.agent_class == AgentClass::pedestrian) continue;
        if (boxes_overlap(a, b)) {
          events.push_back({frame.time_s, SafetyEventType::collision, a.id, b.id});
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
