#include "predictor/intents/intent_generator.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>

namespace intentloop {
namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

std::string_view to_string(IntentMode mode) {
  switch (mode) {
    case IntentMode::static_points: return "static";
    case IntentMode::dynamic: return "dynamic";
    case IntentMode::mixed: return "mixed";
    case IntentMode::adaptive: return "adaptive";
  }
  return "unknown";
}

std::optional<IntentMode> parse_intent_mode(std::string_view name) {
  for (IntentMode m : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed, IntentMode::adaptive}) {
    if (name == to_string(m)) return m;
  }
  return std::nullopt;
}

Eigen::Vector2d to_agent_frame(const AgentPose& agent, const Eigen::Vector2d& point_m) {
  const double c = std::cos(agent.heading_rad), s = std::sin(agent.heading_rad);
  const Eigen::Vector2d d = point_m - agent.position_m;
  return {c * d.x() + s * d.y(), -s * d.x() + c * d.y()};
}

Eigen::Vector2d to_map_frame(const AgentPose& agent, const Eigen::Vector2d& local_m) {
  const double c = std::cos(agent.heading_rad), s = std::sin(agent.heading_rad);
  return agent.position_m + Eigen::Vector2d(c * local_m.x() - s * local_m.y(), s * local_m.x() + c * local_m.y());
}

IntentGenerator::IntentGenerator(const LaneGraph& graph, StaticIntents statics, IntentParams params)
    : graph_(graph), statics_(std::move(statics)), params_(params) {
  if (statics_.k != params_.k) {
    throw std::invalid_argument("IntentGenerator: the static set has k = " + std::to_string(statics_.k) +
                                " points per class, the generator wants " + std::to_string(params_.k));
  }
  if (!(params_.mixed_dynamic_weight > 0.0) || !(params_.mixed_static_weight > 0.0)) {
    throw std::invalid_argument("IntentGenerator: mixed weights must be positive, got " +
                                std::to_string(params_.mixed_dynamic_weight) + ":" +
                                std::to_string(params_.mixed_static_weight));
  }
}

Intents IntentGenerator::generate(const AgentPose& agent, IntentMode mode) const {
  if (mode == IntentMode::adaptive) {
    throw std::invalid_argument("adaptive intents are chosen per target from its history by the adaptive predictor, not a set of points");
  }
  Intents out;
  out.mode_requested = mode;
  out.mode_used = IntentMode::static_points;
  const Eigen::Matrix2Xd& statics = statics_.of(agent.agent_class);
  if (mode == IntentMode::static_points) {
    out.points = statics;
    return out;
  }

  auto t0 = std::chrono::steady_clock::now();
  const LaneAssociation association = associate_lane(graph_, agent, params_.association);
  out.timings.association_s = seconds_since(t0);
  if (!association.ok()) {
    out.fallback = association.fallback;
    out.points = statics;
    return out;
  }
  out.start_nodes = association.start_nodes;

  t0 = std::chrono::steady_clock::now();
  RoadGraphParams road_graph = params_.road_graph;
  road_graph.vclass = agent.vclass;
  out.road_graph = expand_road_graph(graph_, association.start_nodes, road_graph);
  out.timings.road_graph_s = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  Eigen::Matrix2Xd reached(2, static_cast<Eigen::Index>(out.road_graph.nodes.size()));
  for (std::size_t i = 0; i < out.road_graph.nodes.size(); ++i) {
    reached.col(static_cast<Eigen::Index>(i)) = to_agent_frame(agent, graph_.node(out.road_graph.nodes[i].node).position);
  }
  const KMeansParams kp{.k = params_.k, .seed = params_.seed, .local_trials = params_.kmeans_local_trials};
  KMeansResult dynamic = kmeans(reached, {}, kp);
  out.kmeans_padded = dynamic.padded;
  if (mode == IntentMode::dynamic) {
    out.points = std::move(dynamic.centres);
  } else {
    // Pool dynamic (weight 3) and static (weight 1) and cluster again to k.
    Eigen::Matrix2Xd pooled(2, 2 * params_.k);
    pooled << dynamic.centres, statics;
    std::vector<double> weights(static_cast<std::size_t>(2 * params_.k), params_.mixed_static_weight);
    std::fill(weights.begin(), weights.begin() + params_.k, params_.mixed_dynamic_weight);
    out.points = kmeans(pooled, weights, kp).centres;
  }
  out.timings.kmeans_s = seconds_since(t0);
  out.mode_used = mode;
  return out;
}

}  // namespace intentloop
