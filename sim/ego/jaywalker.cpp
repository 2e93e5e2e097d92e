#include "sim/ego/jaywalker.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/time_base.hpp"

namespace intentloop {
namespace {

// Where the lane ends it meets a junction, and with it any crossing.
constexpr double kClearOfJunction_m = 10.0;

// How far the step-out point stands off the outermost lane's outer edge: on the kerb.
constexpr double kOnTheKerb_m = 0.5;

}  // namespace

bool Jaywalker::try_start(const LaneGraph& graph, LaneId ego_lane, const AgentState& ego, double time_s, SumoSession& session) {
  if (state_ != State::waiting || time_s < spec_.after_s || ego.speed_mps < spec_.min_ego_speed_mps) return false;
  const Lane& lane = graph.lane(ego_lane);
  if (lane.function != LaneFunction::normal) return false;
  const double ego_s_m = graph.node(graph.nearest_node_on_lane(ego_lane, ego.centre_m)).arc_length_m;
  const double step_out_s_m = ego_s_m + spec_.distance_m;
  if (step_out_s_m + kClearOfJunction_m > lane.length_m) return false;
  NodeId at = lane.first_node;
  while (at < lane.last_node() && graph.node(at).arc_length_m < step_out_s_m) ++at;
  const LaneNode& node = graph.node(at);
  // From the ego lane's centre to the road's right edge: its half width and every lane to its right.
  double to_kerb_m = 0.5 * lane.width_m;
  for (LaneId right = lane.right.lane; right != kNoId; right = graph.lane(right).right.lane) to_kerb_m += graph.lane(right).width_m;
  const Eigen::Vector2d left(-std::sin(node.heading_rad), std::cos(node.heading_rad));
  start_m_ = node.position - (to_kerb_m - kOnTheKerb_m) * left;
  direction_ = left;
  walk_length_m_ = to_kerb_m - kOnTheKerb_m + 0.5 * lane.width_m + spec_.beyond_m;
  edge_ = lane.edge_id;
  session.add_person(kJaywalkerId, edge_, std::clamp(step_out_s_m, 0.0, lane.length_m));
  state_ = State::added;
  return true;
}

void Jaywalker::act(const Frame& frame, SumoSession& session) {
  if (state_ != State::added && state_ != State::walking) return;
  // Placed only once SUMO has it in the simulation (from the step after it was added).
  if (std::none_of(frame.agents.begin(), frame.agents.end(), [](const AgentState& a) { return a.id == kJaywalkerId; })) return;
  state_ = State::walking;
  const double walked_m = spec_.speed_mps * kStepLength_s * (steps_walked_ + 1);
  if (walked_m > walk_length_m_ + 1e-9) {
    session.remove_person(kJaywalkerId);
    state_ = State::gone;
    return;
  }
  ++steps_walked_;
  session.place_person(kJaywalkerId, edge_, start_m_ + walked_m * direction_, std::atan2(direction_.y(), direction_.x()));
}

}  // namespace intentloop
