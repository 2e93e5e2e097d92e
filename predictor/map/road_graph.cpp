#include "predictor/map/road_graph.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <queue>
#include <unordered_map>

namespace intentloop {

std::string_view to_string(FallbackReason reason) {
  switch (reason) {
    case FallbackReason::none: return "none";
    case FallbackReason::not_vehicle: return "not_vehicle";
    case FallbackReason::no_lane_within_limit: return "no_lane_within_5m";
    case FallbackReason::heading_misaligned: return "heading_misaligned";
    case FallbackReason::invalid_state: return "invalid_state";
    case FallbackReason::history_off_road_graph: return "history_off_road_graph";
  }
  return "unknown";
}

namespace {

bool aligned(const LaneGraph& graph, NodeId node, double heading_rad, double limit_rad) {
  return std::abs(angle_difference_rad(graph.node(node).heading_rad, heading_rad)) <= limit_rad;
}

// The node the agent is associated with, or nullopt with `result.fallback` set.
// Default: the nearest node within the limit whose heading passes the check, so
// a crossing lane a metre closer at a junction does not hide the agent's own.
// Strict: the single nearest node, then the check.
std::optional<NodeId> assign_node(const LaneGraph& graph, const AgentPose& agent, const LaneAssociationParams& params,
                                  LaneAssociation& result) {
  std::size_t k = params.strict_nearest ? 1 : 32;
  for (;;) {
    const std::vector<NodeHit> nearest = graph.nearest_nodes(agent.position_m, k, agent.vclass);
    if (nearest.empty() || nearest[0].distance_m > params.max_distance_m) {
      if (!nearest.empty()) result.nearest_distance_m = nearest[0].distance_m;
      result.fallback = FallbackReason::no_lane_within_limit;
      return std::nullopt;
    }
    result.nearest_distance_m = nearest[0].distance_m;
    for (const NodeHit& hit : nearest) {
      if (hit.distance_m > params.max_distance_m) break;
      if (aligned(graph, hit.node, agent.heading_rad, params.max_heading_diff_rad)) return hit.node;
      if (params.strict_nearest) break;
    }
    // Every hit so far was within the limit and misaligned: look further, unless
    // the limit or the graph has been exhausted.
    const bool exhausted = params.strict_nearest || nearest.size() < k || nearest.back().distance_m > params.max_distance_m;
    if (exhausted) {
      result.fallback = FallbackReason::heading_misaligned;
      return std::nullopt;
    }
    k *= 4;
  }
}

}  // namespace

LaneAssociation associate_lane(const LaneGraph& graph, const AgentPose& agent, const LaneAssociationParams& params) {
  LaneAssociation result;
  result.nearest_distance_m = std::numeric_limits<double>::infinity();
  if (agent.agent_class != AgentClass::vehicle) {
    result.fallback = FallbackReason::not_vehicle;
    return result;
  }
  if (!agent.position_m.allFinite() || !std::isfinite(agent.heading_rad)) {
    result.fallback = FallbackReason::invalid_state;
    return result;
  }
  const std::optional<NodeId> assigned = assign_node(graph, agent, params, result);
  if (!assigned) return result;
  result.start_nodes.push_back(*assigned);

  // Backwards look: walk upstream from the assigned node. Every lane whose end
  // lies within the window is a place where the road may have split; each of its
  // other successor lanes (branches) offers its node nearest to the agent.
  struct Upstream {
    LaneId lane;
    LaneId came_from;       // the successor we walked back from, kNoId on the assigned lane
    double remaining_m;     // look-back distance left at this lane's end
  };
  const LaneNode& start = graph.node(*assigned);
  std::vector<Upstream> frontier;
  std::vector<LaneId> visited = {start.lane};
  const double left_at_start = params.backwards_look_m - start.arc_length_m;
  if (left_at_start >= 0.0) {
    for (LaneId pred : graph.lane(start.lane).predecessors) frontier.push_back({pred, start.lane, left_at_start});
  }
  while (!frontier.empty()) {
    const Upstream up = frontier.back();
    frontier.pop_back();
    if (std::find(visited.begin(), visited.end(), up.lane) != visited.end()) continue;
    visited.push_back(up.lane);
    const Lane& lane = graph.lane(up.lane);
    if (!lane.vclasses.contains(agent.vclass)) continue;
    for (LaneId branch : lane.successors) {
      if (branch == up.came_from || !graph.lane(branch).vclasses.contains(agent.vclass)) continue;
      const NodeId candidate = graph.nearest_node_on_lane(branch, agent.position_m);
      if ((graph.node(candidate).position - agent.position_m).norm() > params.max_distance_m) continue;
      if (!aligned(graph, candidate, agent.heading_rad, params.max_heading_diff_rad)) continue;
      if (std::find(result.start_nodes.begin(), result.start_nodes.end(), candidate) == result.start_nodes.end()) {
        result.start_nodes.push_back(candidate);
      }
    }
    const double left = up.remaining_m - graph.node(lane.last_node()).arc_length_m;
    if (left >= 0.0) {
      for (LaneId pred : lane.predecessors) frontier.push_back({pred, up.lane, left});
    }
  }
  return result;
}

RoadGraph expand_road_graph(const LaneGraph& graph, const std::vector<NodeId>& starts, const RoadGraphParams& params) {
  RoadGraph out;
  if (starts.empty()) return out;
  // Dense labels indexed by node, reused across calls on this thread and
  // invalidated by a stamp: no hashing and no allocation per expansion (this
  // runs for every vehicle sample).
  struct Label {
    double time_s;
    NodeId parent;
    bool settled;
  };
  struct Scratch {
    const LaneGraph* graph = nullptr;
    std::vector<Label> labels;
    std::vector<std::uint32_t> stamp;
    std::uint32_t current = 0;
  };
  thread_local Scratch scratch;
  if (scratch.graph != &graph || scratch.labels.size() != graph.nodes().size() || scratch.current == UINT32_MAX) {
    scratch.graph = &graph;
    scratch.labels.assign(graph.nodes().size(), Label{});
    scratch.stamp.assign(graph.nodes().size(), 0);
    scratch.current = 0;
  }
  const std::uint32_t stamp = ++scratch.current;
  auto label_of = [&](NodeId n) -> Label* { return scratch.stamp[n] == stamp ? &scratch.labels[n] : nullptr; };
  auto set_label = [&](NodeId n, Label l) {
    scratch.stamp[n] = stamp;
    scratch.labels[n] = l;
  };
  using Entry = std::pair<double, NodeId>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> queue;
  for (NodeId s : starts) {
    if (!graph.lane(graph.node(s).lane).vclasses.contains(params.vclass)) continue;
    set_label(s, {0.0, kNoId, false});
    queue.emplace(0.0, s);
  }
  auto relax = [&](NodeId from, double from_time, double speed_mps, NodeId to) {
    if (!graph.lane(graph.node(to).lane).vclasses.contains(params.vclass)) return;
    const double t = from_time + (graph.node(to).position - graph.node(from).position).norm() / speed_mps;
    if (t > params.horizon_s) return;
    if (const Label* l = label_of(to); l != nullptr && (l->settled || l->time_s <= t)) return;
    set_label(to, {t, from, false});
    queue.emplace(t, to);
  };
  while (!queue.empty()) {
    const auto [time_s, node] = queue.top();
    queue.pop();
    Label& label = *label_of(node);
    if (label.settled || time_s > label.time_s) continue;
    label.settled = true;
    out.nodes.push_back({node, time_s, label.parent});

    const LaneNode& n = graph.node(node);
    const Lane& lane = graph.lane(n.lane);
    const double speed = lane.speed_limit_mps + params.speed_margin_mps;
    if (!(speed > 0.0)) continue;
    if (node < lane.last_node()) {
      relax(node, time_s, speed, node + 1);
    } else {
      for (LaneId next : lane.successors) relax(node, time_s, speed, graph.lane(next).first_node);
    }
    if (params.lane_changes) {
      for (const LaneSide side : {LaneSide::left, LaneSide::right}) {
        const LaneChange& change = side == LaneSide::left ? lane.left : lane.right;
        if (change.lane == kNoId || !change.vclasses.contains(params.vclass)) continue;
        relax(node, time_s, speed, graph.lane_change_node(node, side));
      }
    }
  }
  // Consecutive nodes of a lane that are both reached bound road between them,
  // even when the second came by a lane change rather than along the lane.
  for (ReachedNode& r : out.nodes) {
    const NodeId next = r.node + 1;
    if (r.node >= graph.lane(graph.node(r.node).lane).last_node()) continue;
    const Label* l = label_of(next);
    r.next_reached = l != nullptr && l->settled;
  }
  return out;
}

double road_graph_deviation_m(const LaneGraph& graph, const RoadGraph& road_graph, const Eigen::Vector2d& point_m) {
  double best = std::numeric_limits<double>::infinity();
  for (const ReachedNode& r : road_graph.nodes) {
    const Eigen::Vector2d a = graph.node(r.node).position;
    best = std::min(best, (a - point_m).norm());
    // Segments only along a lane or into a successor lane; a lane change is a
    // jump between lanes, not road.
    if (r.next_reached) best = std::min(best, point_segment_distance_m(point_m, a, graph.node(r.node + 1).position));
    if (r.parent == kNoId) continue;
    const LaneNode& pn = graph.node(r.parent);
    const LaneNode& rn = graph.node(r.node);
    const bool into_successor = pn.lane != rn.lane && graph.lane(pn.lane).last_node() == r.parent &&
                                graph.lane(rn.lane).first_node == r.node;
    if (into_successor) best = std::min(best, point_segment_distance_m(point_m, a, pn.position));
  }
  return best;
}

}  // namespace intentloop
