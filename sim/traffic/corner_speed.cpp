#include "sim/traffic/corner_speed.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include "common/time_base.hpp"
#include "sim/traffic/violations/injector.hpp"

namespace intentloop {
namespace {

constexpr double kNoLimit = std::numeric_limits<double>::infinity();
constexpr std::size_t kMaxLanesAhead = 12;  // internal lanes included; the look-ahead ends long before on any real net

bool is_vehicle_lane(const Lane& lane) {
  const bool driven = lane.function == LaneFunction::normal || lane.function == LaneFunction::internal;
  return driven && lane.permitted.contains(AgentClass::vehicle);
}

double shape_length_m(const LaneGraph& graph, LaneId lane) { return graph.node(graph.lane(lane).last_node()).arc_length_m; }

}  // namespace

std::vector<Corner> slow_corners(const std::vector<Eigen::Vector2d>& shape, double top_speed_mps, const CornerSpeedOptions& options) {
  // Each vertex's turn and where it is along the shape.
  std::vector<double> along_m, turn_rad;
  double length_m = 0.0;
  for (std::size_t i = 1; i + 1 < shape.size(); ++i) {
    const Eigen::Vector2d in = shape[i] - shape[i - 1], out = shape[i + 1] - shape[i];
    length_m += in.norm();
    along_m.push_back(length_m);
    turn_rad.push_back(std::acos(std::clamp(in.dot(out) / (in.norm() * out.norm()), -1.0, 1.0)));
  }
  // SUMO moves the front along the polyline itself, and the reported centre
  // trails it by half a body length (bridge/sumo/body_follower.hpp), so the centre
  // turns by every vertex's angle within that distance: that turn over it is
  // the curvature it drives (a finely sampled arc gives its own radius, a
  // lone kink a tight one).
  std::vector<Corner> corners;
  const double min_turn_rad = options.min_angle_deg * std::numbers::pi / 180.0;
  for (std::size_t i = 0; i < turn_rad.size(); ++i) {
    if (turn_rad[i] == 0.0) continue;
    double turn_within_body_rad = 0.0;
    for (std::size_t j = i; j < turn_rad.size() && along_m[j] - along_m[i] < options.body_length_m; ++j) {
      turn_within_body_rad += turn_rad[j];
    }
    if (turn_within_body_rad < min_turn_rad) continue;
    const double radius_m = options.body_length_m / turn_within_body_rad;
    const double speed_mps = std::sqrt(options.max_lateral_accel_mps2 * radius_m);
    if (speed_mps < top_speed_mps) corners.push_back({along_m[i], speed_mps, radius_m});
  }
  return corners;
}

CornerSpeedGovernor::CornerSpeedGovernor(const LaneGraph& graph, CornerSpeedOptions options)
    : graph_(graph), options_(options), corners_(graph.lanes().size()), corner_near_(graph.lanes().size(), 0) {
  if (options_.max_lateral_accel_mps2 <= 0.0) return;
  for (LaneId id = 0; id < graph.lanes().size(); ++id) {
    const Lane& lane = graph.lane(id);
    if (!is_vehicle_lane(lane)) continue;
    corners_[id] = slow_corners(lane.shape, options_.max_speed_factor * lane.speed_limit_mps, options_);
    if (!corners_[id].empty()) mark_lanes_before(id, corners_[id].front().arc_length_m);
    for (LaneId next : lane.successors) {
      if (!is_vehicle_lane(graph.lane(next))) continue;
      if (const auto joint = slow_joint(id, next)) {
        joints_[joint_key(id, next)] = *joint;
        mark_lanes_before(id, joint->arc_length_m);
      }
    }
  }
}

std::optional<Corner> CornerSpeedGovernor::slow_joint(LaneId from, LaneId to) const {
  // Where one lane's polyline meets the next one's (a broken OpenStreetMap
  // junction turns by 136 degrees there in Berlin): the joint and the first
  // body length of the next lane, as slow_corners takes a vertex.
  const auto& a = graph_.lane(from).shape;
  const auto& b = graph_.lane(to).shape;
  if (a.size() < 2 || b.size() < 2) return std::nullopt;
  std::vector<Eigen::Vector2d> across = {a[a.size() - 2], a.back()};
  across.insert(across.end(), b.begin() + ((b.front() - a.back()).norm() < 1e-6 ? 1 : 0), b.end());
  const double top_speed_mps = options_.max_speed_factor * std::max(graph_.lane(from).speed_limit_mps, graph_.lane(to).speed_limit_mps);
  const auto corners = slow_corners(across, top_speed_mps, options_);
  if (corners.empty() || corners.front().arc_length_m > (a.back() - a[a.size() - 2]).norm() + 1e-9) return std::nullopt;
  Corner joint = corners.front();
  joint.arc_length_m = shape_length_m(graph_, from);
  return joint;
}

void CornerSpeedGovernor::mark_lanes_before(LaneId lane_with_corner, double corner_arc_m) {
  // Every lane from whose end the corner lies within the look-ahead, walking
  // backwards by the shortest distance.
  corner_near_[lane_with_corner] = 1;
  std::unordered_map<LaneId, double> to_corner_m = {{lane_with_corner, corner_arc_m}};  // from a lane's start
  std::vector<LaneId> open = {lane_with_corner};
  while (!open.empty()) {
    const LaneId lane = open.back();
    open.pop_back();
    const double from_start_m = to_corner_m.at(lane);
    if (from_start_m > options_.lookahead_m) continue;
    for (LaneId before : graph_.lane(lane).predecessors) {
      corner_near_[before] = 1;  // its end is from_start_m before the corner
      const double before_start_m = from_start_m + shape_length_m(graph_, before);
      const auto known = to_corner_m.find(before);
      if (known != to_corner_m.end() && known->second <= before_start_m) continue;
      to_corner_m[before] = before_start_m;
      open.push_back(before);
    }
  }
}

std::size_t CornerSpeedGovernor::lanes_with_corners() const {
  return static_cast<std::size_t>(std::count_if(corners_.begin(), corners_.end(), [](const auto& c) { return !c.empty(); }));
}

void CornerSpeedGovernor::act(const Frame& frame, SumoSession& session, const ViolationInjector* injector, const std::string& spared) {
  for (const AgentState& a : frame.agents) {
    if (a.agent_class != AgentClass::vehicle) continue;
    govern(a, session, a.id == spared || (injector != nullptr && injector->scripts(a.id)));
  }
  forget_departed(frame);
}

void CornerSpeedGovernor::govern(const AgentState& a, SumoSession& session, bool skipped) {
  const auto known = governed_.find(a.id);
  const bool capped = known != governed_.end() && known->second.cap_mps >= 0.0;
  const auto lane = a.lane_id.empty() ? std::nullopt : graph_.find_lane(a.lane_id);
  if (skipped || !lane || !corner_near_[*lane]) {
    if (capped) set_cap(a.id, known->second, -1.0, session);
    return;
  }
  Governed& g = governed_[a.id];
  const double allowed_mps = allowed_speed_mps(a, *lane, g, session);
  // SUMO's driver gains at most its acceleration in a step: a cap well above
  // the speed it has changes nothing, and costs a command.
  if (allowed_mps < a.speed_mps + 1.5) set_cap(a.id, g, allowed_mps, session);
  else if (g.cap_mps >= 0.0) set_cap(a.id, g, -1.0, session);
}

double CornerSpeedGovernor::allowed_speed_mps(const AgentState& a, LaneId lane, Governed& g, SumoSession& session) {
  // SUMO drives the front bumper along the lanes, and it reaches a corner first.
  const Eigen::Vector2d forward(std::cos(a.heading_rad), std::sin(a.heading_rad));
  const Eigen::Vector2d front_m = a.centre_m + 0.5 * a.length_m * forward;
  if (g.lane != lane) {  // a new lane: where on it, and the lanes after it on the route
    g.lane = lane;
    g.node = graph_.nearest_node_on_lane(lane, front_m);
    g.ahead = lanes_ahead(lane, a.id, g, session);
  } else {  // on from last step's node
    const LaneGraph& graph = graph_;
    auto gap_m = [&](NodeId n) { return (graph.node(n).position - front_m).squaredNorm(); };
    while (g.node < graph.lane(lane).last_node() && gap_m(g.node + 1) < gap_m(g.node)) ++g.node;
  }
  // Where the front will be after the coming step: the cap holds for that step.
  double start_m = -graph_.node(g.node).arc_length_m - a.speed_mps * kStepLength_s;
  double allowed_mps = kNoLimit;
  for (std::size_t k = 0; k <= g.ahead.size() && start_m <= options_.lookahead_m; ++k) {
    const LaneId at = k == 0 ? lane : g.ahead[k - 1];
    auto brake_for = [&](const Corner& c) {
      const double ahead_m = start_m + c.arc_length_m;
      if (ahead_m < -a.length_m || ahead_m > options_.lookahead_m) return;  // the whole vehicle is past it, or too far
      const double speed_mps = std::sqrt(c.speed_mps * c.speed_mps + 2.0 * options_.braking_mps2 * std::max(0.0, ahead_m));
      allowed_mps = std::min(allowed_mps, speed_mps);
    };
    for (const Corner& c : corners_[at]) brake_for(c);
    if (k < g.ahead.size()) {
      if (const auto joint = joints_.find(joint_key(at, g.ahead[k])); joint != joints_.end()) brake_for(joint->second);
    }
    start_m += shape_length_m(graph_, at);
  }
  return allowed_mps;
}

std::vector<LaneId> CornerSpeedGovernor::lanes_ahead(LaneId lane, const std::string& id, Governed& g, SumoSession& session) const {
  std::vector<LaneId> out;
  double beyond_end_m = 0.0;  // from `lane`'s end
  for (LaneId at = lane; out.size() < kMaxLanesAhead && beyond_end_m <= options_.lookahead_m;) {
    at = next_lane(at, id, g, session);
    if (at == kNoId) break;
    out.push_back(at);
    beyond_end_m += shape_length_m(graph_, at);
  }
  return out;
}

LaneId CornerSpeedGovernor::next_lane(LaneId lane, const std::string& id, Governed& g, SumoSession& session) const {
  const Lane& l = graph_.lane(lane);
  if (l.function != LaneFunction::normal) return l.successors.size() == 1 ? l.successors.front() : kNoId;
  const std::string* next_edge = next_route_edge(l.edge_id, id, g, session);
  if (next_edge == nullptr) return kNoId;
  for (LaneId after : l.successors) {
    // Through the junction's internal lanes (one way each) to the next normal lane.
    LaneId reached = after;
    for (std::size_t hops = 0; hops < kMaxLanesAhead && graph_.lane(reached).function != LaneFunction::normal; ++hops) {
      const auto& next = graph_.lane(reached).successors;
      if (next.size() != 1) break;
      reached = next.front();
    }
    if (graph_.lane(reached).edge_id == *next_edge) return after;
  }
  return kNoId;
}

const std::string* CornerSpeedGovernor::next_route_edge(const std::string& edge, const std::string& id, Governed& g,
                                                        SumoSession& session) const {
  auto find = [&](std::size_t from) {
    for (std::size_t i = from; i < g.route.size(); ++i) {
      if (g.route[i] == edge) return i;
    }
    return g.route.size();
  };
  if (g.route.empty()) g.route = session.route(id);
  std::size_t at = find(g.route_index);
  if (at == g.route.size()) at = find(0);
  if (at == g.route.size() && g.rerouted_at_edge != edge) {
    // Rerouted since it was read (a violation's hand-back does that): read once more.
    g.rerouted_at_edge = edge;
    g.route = session.route(id);
    at = find(0);
  }
  if (at + 1 >= g.route.size()) return nullptr;
  g.route_index = at;
  return &g.route[at + 1];
}

void CornerSpeedGovernor::set_cap(const std::string& id, Governed& g, double cap_mps, SumoSession& session) {
  if (g.own_max_speed_mps <= 0.0) g.own_max_speed_mps = session.max_speed(id);
  session.set_max_speed(id, cap_mps < 0.0 ? g.own_max_speed_mps : std::min(cap_mps, g.own_max_speed_mps));
  g.cap_mps = cap_mps;
  ++commands_;
}

void CornerSpeedGovernor::forget_departed(const Frame& frame) {
  if (governed_.size() < 2 * frame.agents.size() + 64) return;
  std::unordered_set<std::string_view> present;
  for (const AgentState& a : frame.agents) present.insert(a.id);
  std::erase_if(governed_, [&](const auto& entry) { return !present.contains(entry.first); });
}

}  // namespace intentloop
