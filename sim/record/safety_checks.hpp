#pragma once
// Our own collision and off-road checks. SUMO reports neither for vehicles moved
// with moveToXY, and deletes vehicles that leave the road, so every step is
// checked here from oriented boxes and the lane polygons.

#include <string>
#include <vector>

#include "bridge/sumo/sumo_session.hpp"
#include "predictor/map/lane_graph.hpp"

namespace intentloop {

enum class SafetyEventType : std::uint8_t { collision = 0, offroad = 1 };
const char* to_string(SafetyEventType type);

struct SafetyEvent {
  double time_s = 0.0;
  SafetyEventType type = SafetyEventType::collision;
  std::string agent;  ///< For collisions the smaller id of the pair.
  std::string other;  ///< The other agent of a collision; "" for off-road.
};

struct SafetyParams {
  /// Pedestrians share sidewalks in SUMO's striping model and overlap each other
  /// routinely; their mutual contacts are not collisions.
  bool pedestrian_pairs = false;
};

/// Collisions: every pair of agents whose boxes (centre, heading, length, width)
/// intersect with positive area. Off-road: a road vehicle whose centre lies
/// outside the polygon of every lane its vClass may use (a car on a bus lane is
/// off-road). One event per condition per step, sorted.
std::vector<SafetyEvent> check_safety(const Frame& frame, const LaneGraph& graph, const SafetyParams& params = {});

}  // namespace intentloop
