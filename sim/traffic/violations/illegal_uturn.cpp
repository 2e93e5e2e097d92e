// Illegal U-turn: mid-block, across the median onto an oncoming lane that no
// turnaround connection leads to, along a clothoid-joined half circle.

#include <algorithm>
#include <cmath>

#include "sim/traffic/violations/kind.hpp"

namespace intentloop::violations {
namespace {

class UturnRun final : public ScriptedRun {
 public:
  UturnRun(std::size_t record, std::vector<Pose> poses, std::string destination)
      : ScriptedRun(record, std::move(poses)), destination_(std::move(destination)) {}

 private:
  bool after_path(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) override {
    hand_back(agent.id, frame.time_s, session, book);
    // Its old route led the other way: send it to the same destination from here.
    if (!destination_.empty()) {
      const std::string edge = agent.lane_id.substr(0, agent.lane_id.rfind('_'));
      if (edge != destination_) session.change_target(agent.id, destination_);
    }
    return false;
  }
  std::string destination_;
};

class IllegalUturn final : public Kind {
 public:
  explicit IllegalUturn(const Road& road) : road_(road) {}
  bool scripted() const override { return true; }

  std::unique_ptr<Running> try_start(const ViolationSpec& v, const AgentState& a, const Where& w, const Frame& frame,
                                     SumoSession& session, RecordBook& book) const override {
    const LaneGraph& g = road_.graph();
    const Lane& lane = g.lane(w.lane);
    if (g.node(w.node).arc_length_m < 15.0) return nullptr;  // mid-block, not at the junction
    const KinematicLimits& k = v.limits;
    const double slowest_turn = std::min(std::sqrt(k.max_lateral_accel_mps2 * k.min_turn_radius_m),
                                         k.max_yaw_rate_rad_s * k.min_turn_radius_m);
    const double lead_in = std::max(3.0, (a.speed_mps * a.speed_mps - slowest_turn * slowest_turn) / (1.2 * k.max_decel_mps2)) + 2.0;
    const Eigen::Vector2d turn_point = a.centre_m + lead_in * w.forward;
    std::optional<std::pair<LaneId, double>> target;
    for (const auto& candidate : road_.oncoming_lanes(turn_point, w.forward, lane.edge_id)) {
      if (candidate.second >= 2.0 * k.min_turn_radius_m) {
        target = candidate;
        break;
      }
    }
    if (!target) return nullptr;
    const double radius = 0.5 * target->second;
    // Clothoid transitions long enough for the yaw-acceleration limit at the turn's speed.
    const double turn_speed = std::min(std::sqrt(k.max_lateral_accel_mps2 * radius), k.max_yaw_rate_rad_s * radius);
    const double transition_m = std::max(2.0, 1.2 * turn_speed * turn_speed / (radius * k.max_yaw_accel_rad_s2));
    const Lane& opposite = g.lane(target->first);
    // Illegal means no turnaround connection could take the vehicle there.
    if (road_.connected(lane.edge_id, opposite.edge_id)) return nullptr;
    const double lead_out = 6.0;
    const Eigen::Vector2d end_point = turn_point + target->second * w.left;
    const LaneNode& end_node = g.node(g.nearest_node_on_lane(target->first, end_point));
    const double opposite_remaining = g.node(opposite.last_node()).arc_length_m - end_node.arc_length_m;
    // Room on the opposite lane for SUMO to take over before the next junction.
    if (end_node.arc_length_m < 2.0 || opposite_remaining < lead_out + 30.0) return nullptr;
    const double heading = std::atan2(w.forward.y(), w.forward.x());
    const auto path = uturn_path(a.centre_m, heading, lead_in, target->second, lead_out, transition_m);
    if (path.empty()) return nullptr;
    double reach_m = 0.0;  // how far ahead the turn goes
    for (const Eigen::Vector2d& p : path) reach_m = std::max(reach_m, w.forward.dot(p - a.centre_m));
    if (w.remaining_m < reach_m + 5.0 || !road_.straight_ahead(w, reach_m + 5.0)) return nullptr;
    auto poses = drive_path(path, a.speed_mps, a.speed_mps, 1.8 * turn_speed, k, road_.step_s(), a.accel_mps2);
    if (!poses || !road_.path_is_free(*poses, frame, a.id)) return nullptr;
    const std::vector<std::string> route = session.route(a.id);
    const std::size_t record = book.add(a.id, ViolationType::illegal_uturn, frame.time_s,
                                        lane.id + " -> " + opposite.id + " (radius " + fmt3(radius) + " m)");
    auto run = std::make_unique<UturnRun>(record, std::move(*poses), route.empty() ? std::string() : route.back());
    run->start(a.id, ViolationPhase::manoeuvre, frame.time_s, session, book);
    return run;
  }

 private:
  const Road& road_;
};

}  // namespace

std::unique_ptr<Kind> make_illegal_uturn(const Road& road) { return std::make_unique<IllegalUturn>(road); }

}  // namespace intentloop::violations
