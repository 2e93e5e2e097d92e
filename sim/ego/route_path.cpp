#include "sim/ego/route_path.hpp"

#include <set>
#include <stdexcept>
#include <tuple>

namespace intentloop {

RouteLanes::RouteLanes(const LaneGraph& graph, std::vector<std::string> edges) : graph_(graph), edges_(std::move(edges)) {
  if (edges_.empty()) throw std::invalid_argument("ego route: no edges");
  std::set<std::string> known;
  for (const Lane& l : graph_.lanes()) known.insert(l.edge_id);
  for (const std::string& e : edges_) {
    if (!known.contains(e)) throw std::invalid_argument("ego route: edge '" + e + "' is not in the map " + graph_.source());
  }
}

std::optional<std::size_t> RouteLanes::advance_to(const std::string& edge) {
  for (std::size_t i = index_; i < edges_.size(); ++i) {
    if (edges_[i] == edge) return index_ = i;
  }
  return std::nullopt;
}

LaneId RouteLanes::through_junction(LaneId lane) const {
  // Internal lanes chain at most a few deep (via lanes); a bound keeps a bad map from looping.
  for (int depth = 0; depth < 8 && lane != kNoId; ++depth) {
    const Lane& l = graph_.lane(lane);
    if (l.function != LaneFunction::internal) return lane;
    lane = l.successors.empty() ? kNoId : l.successors.front();
  }
  return kNoId;
}

LaneId RouteLanes::next_lane(LaneId lane, std::size_t index) const {
  if (index + 1 >= edges_.size()) return kNoId;
  for (LaneId s : graph_.lane(lane).successors) {
    const LaneId reached = through_junction(s);
    if (reached != kNoId && graph_.lane(reached).edge_id == edges_[index + 1]) return s;
  }
  return kNoId;
}

bool RouteLanes::continues_route(LaneId lane, std::size_t index) const {
  return index + 1 >= edges_.size() || next_lane(lane, index) != kNoId;
}

int RouteLanes::lane_change_towards_route(LaneId lane, std::size_t index, VClass vclass) const {
  if (continues_route(lane, index)) return 0;
  // The nearest lane of the edge that continues, on either side, reached one change at a time.
  for (int side : {+1, -1}) {
    LaneId at = lane;
    for (int hops = 0; hops < 8; ++hops) {
      const LaneChange& change = side > 0 ? graph_.lane(at).left : graph_.lane(at).right;
      if (change.lane == kNoId || !change.vclasses.contains(vclass)) break;
      at = change.lane;
      if (continues_route(at, index)) return side;
    }
  }
  return 0;
}

std::pair<double, double> RouteLanes::room_m(LaneId lane, VClass vclass, bool next_lanes) const {
  const Lane& l = graph_.lane(lane);
  // A junction's internal lanes side by side cross or part: none is room for another.
  const bool inside_junction = l.function == LaneFunction::internal;
  const auto side = [&](const LaneChange& c) {
    const bool usable = next_lanes && !inside_junction && c.lane != kNoId && graph_.lane(c.lane).vclasses.contains(vclass);
    return 0.5 * l.width_m + (usable ? graph_.lane(c.lane).width_m : 0.0);
  };
  return {side(l.left), side(l.right)};
}

EgoPath RouteLanes::path_ahead(LaneId lane, const Eigen::Vector2d& centre_m, double length_m, VClass vclass, bool next_lanes) const {
  std::vector<EgoPath::Point> points;
  const LaneNode& start = graph_.node(graph_.nearest_node_on_lane(lane, centre_m));
  // s = 0 at the ego's centre: the nearest node is offset by its projection on the lane direction.
  const Eigen::Vector2d dir(std::cos(start.heading_rad), std::sin(start.heading_rad));
  double s = (start.position - centre_m).dot(dir);
  NodeId node = graph_.nearest_node_on_lane(lane, centre_m);
  std::size_t searched_from = index_;
  Eigen::Vector2d last = start.position;
  auto [left_m, right_m] = room_m(lane, vclass, next_lanes);
  points.push_back({start.position, s, graph_.lane(lane).speed_limit_mps, left_m, right_m});
  while (s < length_m) {
    const Lane& l = graph_.lane(lane);
    std::tie(left_m, right_m) = room_m(lane, vclass, next_lanes);
    points.back().left_room_m = std::min(points.back().left_room_m, left_m);  // the segment into this lane: the narrower room
    points.back().right_room_m = std::min(points.back().right_room_m, right_m);
    // Where on the route a normal lane is (internal lanes are between two of its edges).
    std::optional<std::size_t> index;
    if (l.function != LaneFunction::internal) {
      for (std::size_t i = searched_from; i < edges_.size(); ++i) {
        if (edges_[i] == l.edge_id) {
          index = searched_from = i;
          break;
        }
      }
    }
    for (++node; node <= l.last_node(); ++node) {
      const LaneNode& n = graph_.node(node);
      const double step = (n.position - last).norm();
      if (step < 1e-6) continue;
      s += step;
      last = n.position;
      points.push_back({n.position, s, l.speed_limit_mps, left_m, right_m});
    }
    // Next lane: the route's through the junction, else the first successor (a wrong lane runs on).
    LaneId next = index ? next_lane(lane, *index) : kNoId;
    if (next == kNoId && !l.successors.empty()) next = l.successors.front();
    if (next == kNoId || (index && *index + 1 >= edges_.size())) break;  // the route ends here
    lane = next;
    node = graph_.lane(lane).first_node - 1;  // the loop's ++ lands on the first node (unsigned wrap is defined)
  }
  if (points.size() < 2) points.push_back({last + 1.0 * dir, s + 1.0, points.back().speed_limit_mps, left_m, right_m});
  return EgoPath(std::move(points));
}

}  // namespace intentloop
