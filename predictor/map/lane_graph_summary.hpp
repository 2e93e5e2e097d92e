#pragma once
// What `intentloop map info` prints of a lane graph.

#include <nlohmann/json.hpp>

#include "predictor/map/lane_graph.hpp"

namespace intentloop {

/// The counts of `map info --json`: lanes, lanes_by_function, lanes_by_class,
/// lanes_by_vclass, nodes, successor_links, lane_change_links, opposite_links, bbox.
nlohmann::json lane_graph_summary(const LaneGraph& graph);

}  // namespace intentloop
