#pragma once
// Lane association and road-graph expansion for dynamic intention points
// (Demmler et al., Sections "Lane Association" and "Road graph generation").

#include <Eigen/Core>

#include <string_view>
#include <vector>

#include "predictor/map/lane_graph.hpp"

namespace intentloop {

/// The state of an agent at the prediction time, in map coordinates.
struct AgentPose {
  Eigen::Vector2d position_m = Eigen::Vector2d::Zero();  ///< Centre of the agent.
  double heading_rad = 0.0;                              ///< Math convention, from the state history.
  double speed_mps = 0.0;
  AgentClass agent_class = AgentClass::vehicle;
  VClass vclass = VClass::passenger;  ///< Whose lane permissions apply (vehicles).
};

/// Why an agent gets static instead of dynamic intention points.
enum class FallbackReason : std::uint8_t {
  none,                ///< Associated: dynamic points are used.
  not_vehicle,         ///< Cyclists and pedestrians always use static points.
  no_lane_within_limit,  ///< The nearest vehicle-lane node is beyond the proximity limit.
  heading_misaligned,  ///< The nearest node's lane heading differs by more than the limit.
  invalid_state,       ///< Non-finite position or heading.
  /// Adaptive intents only: the last second left the road graph by more than
  /// the tolerance, so the other model answered (predictor/adaptive/adaptive.hpp).
  history_off_road_graph,
};
/// "none", "not_vehicle", "no_lane_within_5m" (with the default limit), …
std::string_view to_string(FallbackReason reason);

struct LaneAssociationParams {
  double max_distance_m = 5.0;          ///< Proximity limit from the agent's centre to the lane node.
  double max_heading_diff_rad = 0.7853981633974483;  ///< 45 degrees.
  double backwards_look_m = 10.0;       ///< How far upstream to look for diverging lanes.
  /// false (default): the nearest node within the limit that passes the heading
  /// check. true: the paper's strict reading, the single nearest node, then the check.
  bool strict_nearest = false;
};

struct LaneAssociation {
  std::vector<NodeId> start_nodes;  ///< Empty when the agent falls back to static points.
  FallbackReason fallback = FallbackReason::none;
  double nearest_distance_m = 0.0;  ///< To the nearest vehicle-lane node (infinite if none).
  bool ok() const { return fallback == FallbackReason::none; }
};

/// The paper's association: the nearest node of a lane admitting the agent's vClass within
/// `max_distance_m` whose heading is within `max_heading_diff_rad` of the
/// agent's (with `strict_nearest`, only the single nearest node is tried); then
/// the backwards look adds, for every lane that splits within
/// `backwards_look_m` upstream, each other branch's nearest node to the agent
/// that passes the same two tests.
LaneAssociation associate_lane(const LaneGraph& graph, const AgentPose& agent, const LaneAssociationParams& params = {});

struct RoadGraphParams {
  double speed_margin_mps = 6.7056;  ///< Added to the speed limit: 15 mph, the paper's largest observed violation.
  double horizon_s = 8.0;            ///< Travel-time budget (the prediction horizon).
  bool lane_changes = true;          ///< Allow lane changes where the markings permit them for `vclass`.
  VClass vclass = VClass::passenger; ///< Only lanes and lane changes this vClass may use.
};

struct ReachedNode {
  NodeId node = kNoId;
  double travel_time_s = 0.0;
  NodeId parent = kNoId;  ///< Previous node on the fastest path; kNoId for a start node.
  bool next_reached = false;  ///< The next node of the same lane is reached too (by whatever path).
};

struct RoadGraph {
  std::vector<ReachedNode> nodes;  ///< In the order Dijkstra settled them (non-decreasing time).
};

/// Dijkstra in travel time from `starts` over the nodes of lanes admitting
/// `params.vclass`. Edges:
/// consecutive nodes of a lane; a lane's last node to each successor lane's first
/// node; a node to the nearest node of a same-edge neighbour where the vClass may
/// change. Cost: Euclidean length / (speed limit at the source node + margin).
/// Nodes reached within the horizon are returned.
RoadGraph expand_road_graph(const LaneGraph& graph, const std::vector<NodeId>& starts, const RoadGraphParams& params = {});

/// Distance from `point_m` (map frame) to the road graph: to the nearest reached
/// node, to the lane between two consecutive reached nodes of a lane (however
/// each was reached), or to the link from a lane's last node to a successor's
/// first node that the fastest path took.
/// Infinite for an empty graph.
double road_graph_deviation_m(const LaneGraph& graph, const RoadGraph& road_graph, const Eigen::Vector2d& point_m);

}  // namespace intentloop
