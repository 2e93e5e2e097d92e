// The shared parts of every violation type: the road around a vehicle, the
// record book and the scripted drive.

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "sim/traffic/violations/kind.hpp"

namespace intentloop::violations {

Road::Road(const SumoNet& net, double step_s) : net_(net), step_s_(step_s) {
  const LaneGraph& g = net.graph;
  for (LaneId id = 0; id < g.lanes().size(); ++id) {
    const Lane& lane = g.lane(id);
    if (lane.function == LaneFunction::normal && lane.permitted.contains(AgentClass::vehicle)) {
      edge_lanes_[lane.edge_id].push_back(id);
    }
  }
  for (auto& [edge, lanes] : edge_lanes_) {
    std::sort(lanes.begin(), lanes.end(), [&](LaneId a, LaneId b) { return g.lane(a).index < g.lane(b).index; });
  }
  for (const SumoConnection& c : net.connections) connected_edges_.insert({g.lane(c.from).edge_id, g.lane(c.to).edge_id});
}

const std::vector<LaneId>* Road::edge_lanes(const std::string& edge) const {
  const auto it = edge_lanes_.find(edge);
  return it == edge_lanes_.end() ? nullptr : &it->second;
}

bool Road::connected(const std::string& from_edge, const std::string& to_edge) const {
  return connected_edges_.contains({from_edge, to_edge});
}

std::optional<Where> Road::where_is(const AgentState& a) const {
  const LaneGraph& g = graph();
  if (a.lane_id.empty() || a.lane_id.front() == ':') return std::nullopt;
  const auto lane = g.find_lane(a.lane_id);
  if (!lane) return std::nullopt;
  const Lane& l = g.lane(*lane);
  if (l.function != LaneFunction::normal || !l.permitted.contains(AgentClass::vehicle)) return std::nullopt;
  Where w;
  w.lane = *lane;
  w.node = g.nearest_node_on_lane(*lane, a.centre_m);
  const LaneNode& n = g.node(w.node);
  w.forward = Eigen::Vector2d(std::cos(n.heading_rad), std::sin(n.heading_rad));
  w.left = Eigen::Vector2d(-w.forward.y(), w.forward.x());
  w.lateral_m = w.left.dot(a.centre_m - n.position);
  w.remaining_m = g.node(l.last_node()).arc_length_m - n.arc_length_m;
  return w;
}

std::vector<Eigen::Vector2d> Road::centreline_ahead(const Where& w, const Eigen::Vector2d& centre_m) const {
  // From level with the vehicle, so a path along it starts where the vehicle is.
  const LaneGraph& g = graph();
  const Eigen::Vector2d at = g.node(w.node).position;
  const double along = w.forward.dot(centre_m - at);
  std::vector<Eigen::Vector2d> out = {at + along * w.forward};
  for (NodeId n = w.node; n <= g.lane(w.lane).last_node(); ++n) {
    if (w.forward.dot(g.node(n).position - out.front()) > 0.05) out.push_back(g.node(n).position);
  }
  return out;
}

bool Road::straight_ahead(const Where& w, double length_m) const {
  // The scripted paths assume a straight road.
  const LaneGraph& g = graph();
  const double h0 = g.node(w.node).heading_rad, s0 = g.node(w.node).arc_length_m;
  for (NodeId n = w.node; n <= g.lane(w.lane).last_node() && g.node(n).arc_length_m <= s0 + length_m; ++n) {
    if (std::abs(angle_difference_rad(g.node(n).heading_rad, h0)) > 8.0 * std::numbers::pi / 180.0) return false;
  }
  return true;
}

std::vector<std::pair<LaneId, double>> Road::oncoming_lanes(const Eigen::Vector2d& point, const Eigen::Vector2d& forward,
                                                            const std::string& own_edge) const {
  const LaneGraph& g = graph();
  const Eigen::Vector2d left(-forward.y(), forward.x());
  const double heading = std::atan2(forward.y(), forward.x());
  std::map<LaneId, std::pair<double, double>> best;  // lane -> (|longitudinal|, lateral)
  for (const NodeHit& hit : g.nearest_nodes(point + 8.0 * left, 300, AgentClass::vehicle)) {
    if (hit.distance_m > 14.0) break;
    const LaneNode& n = g.node(hit.node);
    const Lane& lane = g.lane(n.lane);
    if (lane.function != LaneFunction::normal || lane.edge_id == own_edge) continue;
    if (std::abs(angle_difference_rad(n.heading_rad, heading)) < 165.0 * std::numbers::pi / 180.0) continue;
    const Eigen::Vector2d d = n.position - point;
    const double along = std::abs(forward.dot(d)), lateral = left.dot(d);
    if (along > 1.0 || lateral <= 0.0) continue;
    auto [it, inserted] = best.try_emplace(n.lane, along, lateral);
    if (!inserted && along < it->second.first) it->second = {along, lateral};
  }
  std::vector<std::pair<LaneId, double>> out;
  for (const auto& [lane, v] : best) out.push_back({lane, v.second});
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
  return out;
}

bool Road::path_is_free(const std::vector<Pose>& poses, const Frame& frame, const std::string& self) const {
  // An illegal manoeuvre here is reckless, not suicidal.
  constexpr double kClearance_m = 4.0;
  constexpr std::size_t kEvery = 3;
  const Pose& last = poses.back();
  const Eigen::Vector2d last_forward(std::cos(last.heading_rad), std::sin(last.heading_rad));
  const std::size_t beyond = static_cast<std::size_t>(std::llround(2.0 / step_s_));
  for (std::size_t k = 0; k < poses.size() + beyond; k += kEvery) {
    const double tau = static_cast<double>(k + 1) * step_s_;
    const Eigen::Vector2d p =
        k < poses.size() ? poses[k].centre_m
                         : Eigen::Vector2d(last.centre_m + last.speed_mps * static_cast<double>(k + 1 - poses.size()) * step_s_ * last_forward);
    for (const AgentState& a : frame.agents) {
      if (a.id == self || a.id == aimed_at_) continue;
      if ((a.centre_m + tau * a.velocity_mps - p).squaredNorm() < kClearance_m * kClearance_m) return false;
    }
  }
  return true;
}

std::size_t RecordBook::add(const std::string& agent, ViolationType type, double time_s, std::string detail) {
  records_.push_back({agent, type, time_s, std::numeric_limits<double>::infinity(), std::move(detail), {}});
  records_of_[agent].push_back(records_.size() - 1);
  return records_.size() - 1;
}

void RecordBook::open_phase(std::size_t record, ViolationPhase phase, double t, double merge_s) {
  auto& phases = records_[record].phases;
  if (!phases.empty() && phases.back().phase == phase && t - phases.back().end_s <= merge_s + 1e-9) {
    phases.back().end_s = std::numeric_limits<double>::infinity();
    return;
  }
  phases.push_back({phase, t, std::numeric_limits<double>::infinity()});
}

void RecordBook::close_phase(std::size_t record, double t) {
  auto& phases = records_[record].phases;
  if (!phases.empty() && !std::isfinite(phases.back().end_s)) phases.back().end_s = t;
}

bool RecordBook::phase_open(std::size_t record) const {
  const auto& phases = records_[record].phases;
  return !phases.empty() && !std::isfinite(phases.back().end_s);
}

void RecordBook::end(std::size_t record, double t) {
  close_phase(record, t);
  if (!std::isfinite(records_[record].end_s)) records_[record].end_s = t;
}

ViolationLabel RecordBook::label(const std::string& agent, double time_s, double horizon_s, double step_s) const {
  const auto it = records_of_.find(agent);
  return it == records_of_.end() ? ViolationLabel{} : label_of(it->second, time_s, horizon_s, step_s);
}

ViolationLabel RecordBook::label_of(const std::vector<std::size_t>& records, double time_s, double horizon_s, double step_s) const {
  ViolationLabel best;
  for (std::size_t i : records) {
    const ViolationRecord& r = records_[i];
    for (const PhaseSpan& p : r.phases) {
      // Phases span [start_s, end_s): end_s is the first step after the behaviour,
      // so the window must hold a step before it.
      const bool overlaps = p.start_s <= time_s + horizon_s + 1e-9 && p.end_s > time_s + step_s + 1e-9;
      if (overlaps && (best.type == ViolationType::none || p.start_s < best.start_s)) best = {r.type, p.phase, p.start_s};
    }
  }
  return best;
}

std::vector<AgentViolationLabel> RecordBook::labels(double time_s, double horizon_s, double step_s) const {
  std::vector<AgentViolationLabel> out;
  for (const auto& [agent, records] : records_of_) {
    const ViolationLabel l = label_of(records, time_s, horizon_s, step_s);
    if (l.type != ViolationType::none) out.push_back({agent, l});
  }
  std::sort(out.begin(), out.end(), [](const AgentViolationLabel& a, const AgentViolationLabel& b) { return a.agent < b.agent; });
  return out;
}

void ScriptedRun::start(const std::string& id, ViolationPhase phase, double time_s, SumoSession& session, RecordBook& book) {
  session.set_lane_change_mode(id, 0);
  book.open_phase(record(), phase, time_s);
  const Pose& first = poses_[next_pose_++];
  session.place_vehicle(id, first.centre_m, first.heading_rad, first.speed_mps);
}

bool ScriptedRun::advance(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) {
  if (next_pose_ < poses_.size()) {
    const Pose& p = poses_[next_pose_++];
    session.place_vehicle(agent.id, p.centre_m, p.heading_rad, p.speed_mps);
    return true;
  }
  return after_path(agent, frame, session, book);
}

void ScriptedRun::hand_back(const std::string& id, double time_s, SumoSession& session, RecordBook& book) {
  // SUMO now has the vehicle on the lane it was put on.
  session.release_vehicle(id);
  session.set_lane_change_mode(id, kDefaultLaneChangeMode);
  book.close_phase(record(), time_s);
  book.at(record()).end_s = time_s;
}

std::string fmt3(double v) {
  std::ostringstream s;
  s.precision(3);
  s << std::fixed << v;
  return s.str();
}

}  // namespace intentloop::violations
