#pragma once
// The `jaywalker` stress event (JaywalkerSpec, sim/ego/spec.hpp): a scripted
// pedestrian that crosses the ego's lane mid-block, placed by us every step.

#include <Eigen/Core>

#include <string>

#include "bridge/sumo/sumo_session.hpp"
#include "predictor/map/lane_graph.hpp"
#include "sim/ego/spec.hpp"

namespace intentloop {

class Jaywalker {
 public:
  explicit Jaywalker(const JaywalkerSpec& spec) : spec_(spec) {}

  /// Once: adds the pedestrian on the kerb `distance` ahead of the ego if its
  /// lane runs on that far and 10 m more (mid-block, no crossing there), the
  /// ego is fast enough and the time has come. Returns whether it started now.
  bool try_start(const LaneGraph& graph, LaneId ego_lane, const AgentState& ego, double time_s, SumoSession& session);
  /// Every step: walks it on across the lane, and out of the simulation at the end.
  void act(const Frame& frame, SumoSession& session);
  bool started() const { return state_ != State::waiting; }

 private:
  enum class State { waiting, added, walking, gone };
  JaywalkerSpec spec_;
  State state_ = State::waiting;
  std::string edge_;
  Eigen::Vector2d start_m_ = Eigen::Vector2d::Zero(), direction_ = Eigen::Vector2d::UnitX();
  double walk_length_m_ = 0.0;
  int steps_walked_ = 0;
};

}  // namespace intentloop
