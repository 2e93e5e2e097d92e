#include "sim/viz/intents_view.hpp"

#include <string>

#include "sim/viz/figure.hpp"
#include "sim/viz/map_view.hpp"

namespace intentloop {
namespace {

Rgba mode_colour(IntentMode mode) {
  switch (mode) {
    case IntentMode::static_points: return {0.15, 0.65, 0.20, 1.0};
    case IntentMode::dynamic: return {0.15, 0.35, 0.90, 1.0};
    case IntentMode::mixed: return {1.00, 0.55, 0.00, 1.0};
    case IntentMode::adaptive: return {0.55, 0.20, 0.70, 1.0};
  }
  return {0, 0, 0, 1};
}

}  // namespace

void render_intents(const LaneGraph& graph, const IntentFigure& fig, const std::filesystem::path& path, int long_side_px) {
  // Extent: everything that is drawn apart from the lanes, plus a margin.
  Eigen::Vector2d lo = fig.agent.position_m, hi = fig.agent.position_m;
  auto grow = [&](const Eigen::Vector2d& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  for (const Intents& in : fig.intents) {
    for (Eigen::Index i = 0; i < in.points.cols(); ++i) grow(to_map_frame(fig.agent, in.points.col(i)));
    for (const ReachedNode& r : in.road_graph.nodes) grow(graph.node(r.node).position);
  }
  for (const auto& p : fig.ground_truth) grow(p);
  for (const auto& t : fig.predictions) {
    for (const auto& p : t) grow(p);
  }
  lo -= Eigen::Vector2d(15, 15);
  hi += Eigen::Vector2d(15, 15);

  Figure figure(lo, hi, long_side_px);
  draw_lanes(figure, graph);

  // The road graph once (the dynamic and mixed entries share it).
  for (const Intents& in : fig.intents) {
    if (in.road_graph.nodes.empty()) continue;
    for (const ReachedNode& r : in.road_graph.nodes) {
      figure.dot(graph.node(r.node).position, 1.6, {0.45, 0.65, 1.0, 0.55});
    }
    break;
  }
  for (const auto& p : fig.predictions) figure.polyline(p, {0.1, 0.1, 0.15, 0.8}, 1.8);
  if (fig.ground_truth.size() >= 2) figure.polyline(fig.ground_truth, {0.85, 0.1, 0.1, 0.9}, 3.0);
  figure.box(fig.agent.position_m, fig.agent.heading_rad, fig.agent_length_m, fig.agent_width_m, {0.9, 0.15, 0.15, 0.9},
             {0.4, 0, 0, 1});

  // Mixed (largest marks) first, static stars last: where mixed keeps a static
  // point, both stay visible.
  std::vector<const Intents*> order;
  for (IntentMode m : {IntentMode::mixed, IntentMode::dynamic, IntentMode::static_points}) {
    for (const Intents& in : fig.intents) {
      if (in.mode_requested == m) order.push_back(&in);
    }
  }
  std::vector<std::pair<std::string, Rgba>> legend;
  for (const Intents* entry : order) {
    const Intents& in = *entry;
    const Rgba colour = mode_colour(in.mode_requested);
    for (Eigen::Index i = 0; i < in.points.cols(); ++i) {
      const Eigen::Vector2d p = to_map_frame(fig.agent, in.points.col(i));
      if (in.mode_requested == IntentMode::static_points) figure.star(p, 5.5, colour);
      else figure.dot(p, in.mode_requested == IntentMode::mixed ? 7.0 : 4.0, colour, {0, 0, 0, 0.7});
    }
    std::string label = std::string(to_string(in.mode_requested)) + " intention points";
    if (in.mode_used != in.mode_requested) label += " (fell back: " + std::string(to_string(in.fallback)) + ")";
    legend.emplace_back(label, colour);
  }
  legend.emplace_back("road graph (8 s)", Rgba{0.45, 0.65, 1.0, 1.0});
  legend.emplace_back("agent / ground truth", Rgba{0.9, 0.15, 0.15, 1.0});
  if (!fig.predictions.empty()) legend.emplace_back("predictions", Rgba{0.1, 0.1, 0.15, 1.0});
  figure.legend(legend);
  figure.scale_bar();
  figure.save(path);
}

}  // namespace intentloop
