#pragma once
// What `intentloop map info` and `map render` show of a lane graph.

#include <filesystem>

#include <nlohmann/json.hpp>

#include "predictor/lane_graph.hpp"
#include "sim/figure.hpp"

namespace intentloop {

/// The counts of `map info --json`: lanes, lanes_by_function, lanes_by_class,
/// nodes, successor_links, lane_change_links, opposite_links, bbox.
nlohmann::json lane_graph_summary(const LaneGraph& graph);

/// Colour of a lane by the most motorised class it admits.
Rgba lane_colour(const Lane& lane);

/// Lanes as bands of their width, coloured by class, with direction arrows.
void draw_lanes(Figure& figure, const LaneGraph& graph);

/// A whole-map figure with legend and scale bar, written to `path` (.png or .svg).
void render_lane_graph(const LaneGraph& graph, const std::filesystem::path& path, int long_side_px = 1600);

}  // namespace intentloop
