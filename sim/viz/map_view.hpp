#pragma once
// What `intentloop map render` draws of a lane graph.

#include <filesystem>

#include "predictor/map/lane_graph.hpp"
#include "sim/viz/figure.hpp"

namespace intentloop {

/// Colour of a lane by the most motorised class it admits.
Rgba lane_colour(const Lane& lane);

/// Lanes as bands of their width, coloured by class, with direction arrows.
void draw_lanes(Figure& figure, const LaneGraph& graph);

/// A whole-map figure with legend and scale bar, written to `path` (.png or .svg).
void render_lane_graph(const LaneGraph& graph, const std::filesystem::path& path, int long_side_px = 1600);

}  // namespace intentloop
