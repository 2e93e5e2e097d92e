#include "predictor/map/lane_graph_summary.hpp"

namespace intentloop {

nlohmann::json lane_graph_summary(const LaneGraph& graph) {
  const LaneGraphCounts c = graph.counts();
  nlohmann::json j;
  j["source"] = graph.source();
  j["lanes"] = c.lanes;
  for (int f = 0; f < kLaneFunctionCount; ++f) {
    j["lanes_by_function"][to_string(static_cast<LaneFunction>(f))] = c.lanes_by_function[f];
  }
  // "vehicle" as a user means it: lanes a passenger car may use (bus and
  // delivery lanes admit other motor classes only); lanes_by_vclass has the rest.
  j["lanes_by_class"]["vehicle"] = c.lanes_by_vclass[static_cast<std::size_t>(VClass::passenger)];
  j["lanes_by_class"]["cyclist"] = c.lanes_by_class[static_cast<int>(AgentClass::cyclist)];
  j["lanes_by_class"]["pedestrian"] = c.lanes_by_class[static_cast<int>(AgentClass::pedestrian)];
  j["lanes_by_class"]["any_motor_vehicle"] = c.lanes_by_class[static_cast<int>(AgentClass::vehicle)];
  for (int v = 0; v <= static_cast<int>(VClass::pedestrian); ++v) {  // the road classes
    j["lanes_by_vclass"][std::string(to_string(static_cast<VClass>(v)))] = c.lanes_by_vclass[static_cast<std::size_t>(v)];
  }
  j["nodes"] = c.nodes;
  j["max_node_spacing_m"] = graph.options().max_node_spacing_m;
  j["successor_links"] = c.successor_links;
  j["lane_change_links"] = c.lane_change_links;
  j["opposite_links"] = c.opposite_links;
  const auto [lo, hi] = graph.bounding_box();
  j["bbox"] = {{"min_x_m", lo.x()}, {"min_y_m", lo.y()}, {"max_x_m", hi.x()}, {"max_y_m", hi.y()}};
  return j;
}

}  // namespace intentloop
