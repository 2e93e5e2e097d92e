#pragma once
// One interface for static, dynamic and mixed intention points.

#include <Eigen/Core>

#include <optional>
#include <string_view>
#include <vector>

#include "predictor/map/lane_graph.hpp"
#include "predictor/map/road_graph.hpp"
#include "predictor/intents/static_intents.hpp"

namespace intentloop {

/// adaptive is no set of points: per target, the dynamic model where the
/// target's last second followed the road graph and another model where it did
/// not (predictor/adaptive/adaptive.hpp). The generator refuses it.
enum class IntentMode : std::uint8_t { static_points, dynamic, mixed, adaptive };
std::string_view to_string(IntentMode mode);  ///< "static", "dynamic", "mixed", "adaptive"
std::optional<IntentMode> parse_intent_mode(std::string_view name);

struct IntentParams {
  int k = 64;  ///< Intention points per agent (MTR's decoder queries).
  LaneAssociationParams association;
  RoadGraphParams road_graph;
  double mixed_dynamic_weight = 3.0;  ///< The paper's 3:1 dynamic:static weighting.
  double mixed_static_weight = 1.0;
  std::uint64_t seed = 0;  ///< k-means seed; the same agent and seed give the same points.
  int kmeans_local_trials = 0;  ///< See KMeansParams::local_trials.
};

struct IntentTimings {
  double association_s = 0, road_graph_s = 0, kmeans_s = 0;
};

struct Intents {
  IntentMode mode_requested = IntentMode::static_points;
  IntentMode mode_used = IntentMode::static_points;  ///< After fallback.
  FallbackReason fallback = FallbackReason::none;    ///< Why mode_used differs from the request.
  Eigen::Matrix2Xd points;                           ///< 2 x k, agent frame, metres.
  std::vector<NodeId> start_nodes;
  RoadGraph road_graph;       ///< Filled whenever the agent was associated (dynamic and mixed).
  bool kmeans_padded = false; ///< The road graph had fewer distinct nodes than k (see KMeansResult).
  IntentTimings timings;
};

/// Map point -> agent frame (origin at the agent, +x along its heading, +y left).
Eigen::Vector2d to_agent_frame(const AgentPose& agent, const Eigen::Vector2d& point_m);
/// Agent frame -> map.
Eigen::Vector2d to_map_frame(const AgentPose& agent, const Eigen::Vector2d& local_m);

class IntentGenerator {
 public:
  /// Throws std::invalid_argument when a static set's k differs from params.k or
  /// the mixed weights are not positive.
  IntentGenerator(const LaneGraph& graph, StaticIntents statics, IntentParams params = {});

  /// Exactly params.k points. Dynamic and mixed fall back to static for
  /// non-vehicles and for vehicles without a lane association. Throws
  /// std::invalid_argument for IntentMode::adaptive.
  Intents generate(const AgentPose& agent, IntentMode mode) const;

  const IntentParams& params() const { return params_; }
  const StaticIntents& statics() const { return statics_; }
  const LaneGraph& graph() const { return graph_; }

 private:
  const LaneGraph& graph_;
  StaticIntents statics_;
  IntentParams params_;
};

}  // namespace intentloop
