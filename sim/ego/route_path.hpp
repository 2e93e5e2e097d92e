#pragma once
// The ego's route on the lane graph: the path ahead along its lanes (through
// the junctions' internal lanes), and which lane of its edge continues the route.

#include <optional>
#include <string>
#include <vector>

#include "predictor/map/lane_graph.hpp"
#include "sim/ego/planner.hpp"

namespace intentloop {

/// The route's edges and the lane graph; the ego's progress along them.
class RouteLanes {
 public:
  /// Throws std::invalid_argument naming an edge the graph does not have.
  RouteLanes(const LaneGraph& graph, std::vector<std::string> edges);

  /// The index in the route of `edge`, searched from the last one found (a
  /// route may pass an edge twice); nullopt for internal lanes and edges off it.
  std::optional<std::size_t> advance_to(const std::string& edge);

  /// Whether `lane` (a normal lane on route edge `index`) leads, through a
  /// junction, onto the route's next edge; the last edge always does.
  bool continues_route(LaneId lane, std::size_t index) const;

  /// The neighbour lane index (on the same edge) to change to so the route
  /// continues: -1 right, +1 left, 0 stay (already right, or no lane does).
  int lane_change_towards_route(LaneId lane, std::size_t index, VClass vclass) const;

  /// The path from `centre_m` on `lane` along the route for `length_m` (or to
  /// its end), with the room a `vclass` ego has on each side: its lane, and
  /// with `next_lanes` a neighbour lane of its direction too.
  EgoPath path_ahead(LaneId lane, const Eigen::Vector2d& centre_m, double length_m, VClass vclass, bool next_lanes) const;

  const std::vector<std::string>& edges() const { return edges_; }

 private:
  // The successor of `lane` that continues the route after edge `index` (through internal lanes), or kNoId.
  LaneId next_lane(LaneId lane, std::size_t index) const;
  // From `lane`'s centreline to the far edge of it and, on that side, of a
  // neighbour lane admitting `vclass` (none inside a junction).
  std::pair<double, double> room_m(LaneId lane, VClass vclass, bool next_lanes) const;
  // The first normal lane reached from `lane` through internal lanes.
  LaneId through_junction(LaneId lane) const;

  const LaneGraph& graph_;
  std::vector<std::string> edges_;
  std::size_t index_ = 0;
};

}  // namespace intentloop
