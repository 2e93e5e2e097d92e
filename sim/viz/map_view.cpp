#include "sim/viz/map_view.hpp"

#include <algorithm>
#include <cmath>

namespace intentloop {

Rgba lane_colour(const Lane& lane) {
  if (lane.permitted.contains(AgentClass::vehicle)) return {0.55, 0.58, 0.62, 1.0};
  if (lane.permitted.contains(AgentClass::cyclist)) return {0.30, 0.70, 0.35, 1.0};
  if (lane.permitted.contains(AgentClass::pedestrian)) return {0.90, 0.75, 0.50, 1.0};
  return {0.85, 0.85, 0.85, 1.0};
}

void draw_lanes(Figure& figure, const LaneGraph& graph) {
  const double mpp = figure.metres_per_pixel();
  // Pedestrian areas first so roads draw over walking areas.
  auto order = [](const Lane& l) {
    return l.permitted.contains(AgentClass::vehicle) ? 2 : l.permitted.contains(AgentClass::cyclist) ? 1 : 0;
  };
  for (int pass = 0; pass < 3; ++pass) {
    for (const Lane& lane : graph.lanes()) {
      if (order(lane) != pass) continue;
      figure.band(lane.shape, lane_colour(lane), lane.width_m * 0.92);
    }
  }
  // Direction: arrowheads spaced by a fixed screen distance, so they stay legible.
  const double spacing_m = std::max(5.0, 60.0 * mpp);
  const double arrow_px = std::clamp(1.2 / mpp, 3.0, 9.0);
  for (const Lane& lane : graph.lanes()) {
    // Sidewalks are walked both ways: no arrows there.
    const bool directed = lane.permitted.contains(AgentClass::vehicle) || lane.permitted.contains(AgentClass::cyclist);
    if (!directed || lane.function != LaneFunction::normal) continue;  // junction interiors would clutter
    const double length = graph.node(lane.last_node()).arc_length_m;
    const int arrows = std::max(1, static_cast<int>(length / spacing_m));
    for (int k = 0; k < arrows; ++k) {
      const double s = length * (k + 0.5) / arrows;
      const LaneNode& n = graph.node(graph.node_at(static_cast<LaneId>(&lane - graph.lanes().data()), s));
      figure.arrow_head(n.position, n.heading_rad, arrow_px, {0.15, 0.15, 0.2, 0.85});
    }
  }
}

void render_lane_graph(const LaneGraph& graph, const std::filesystem::path& path, int long_side_px) {
  const auto [lo, hi] = graph.bounding_box();
  Figure figure(lo, hi, long_side_px);
  draw_lanes(figure, graph);
  figure.legend({{"vehicle lane", lane_colour(Lane{.permitted = ClassSet::of(AgentClass::vehicle)})},
                 {"cyclist lane", lane_colour(Lane{.permitted = ClassSet::of(AgentClass::cyclist)})},
                 {"pedestrian lane", lane_colour(Lane{.permitted = ClassSet::of(AgentClass::pedestrian)})}});
  figure.scale_bar();
  figure.save(path);
}

}  // namespace intentloop
