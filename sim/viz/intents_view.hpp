#pragma once
// Figures of intention points over the map, coloured as in the paper: static
// green, dynamic blue, mixed orange, the agent (and its ground truth) red.

#include <filesystem>
#include <vector>

#include "predictor/intents/intent_generator.hpp"

namespace intentloop {

struct IntentFigure {
  AgentPose agent;
  double agent_length_m = 4.5;
  double agent_width_m = 1.8;
  std::vector<Intents> intents;               ///< Any of static, dynamic, mixed.
  std::vector<Eigen::Vector2d> ground_truth;  ///< Map frame; drawn in red when given.
  std::vector<std::vector<Eigen::Vector2d>> predictions;  ///< Predicted trajectories (map frame), drawn dark.
};

/// Lanes around the agent, the road graph, the agent box and the points of each
/// Intents entry, cropped to what is shown. Writes .png or .svg atomically.
void render_intents(const LaneGraph& graph, const IntentFigure& figure, const std::filesystem::path& path,
                    int long_side_px = 1200);

}  // namespace intentloop
