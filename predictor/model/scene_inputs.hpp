#pragma once
// A scene as the MTR-style network reads it: agent histories and map polylines
// as tokens, each in its own local frame with its pose beside it, the k nearest
// tokens of every token, and each target's context and intention points.
// Plain arrays, no torch: built and tested without the model.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "predictor/map/lane_graph.hpp"
#include "predictor/model/mtr_config.hpp"
#include "predictor/predictor.hpp"

namespace intentloop {

/// Per-step agent features: x, y, cos, sin of the heading, vx, vy, ax, ay (own
/// frame at t), length, width, class one-hot (3), time one-hot (11), valid.
inline constexpr int kAgentFeatures = 25;
/// Per-point map features: x, y, cos, sin of the direction (polyline frame),
/// permitted classes (3), lane function one-hot (4), speed limit, signal (4:
/// signalled, red, yellow, green; on a lane's last polyline, which holds its stop line).
inline constexpr int kMapFeatures = 16;
/// Label per future step: x, y, vx, vy.
inline constexpr int kFutureFeatures = 4;

/// An agent's ground-truth future (map frame), for training.
struct AgentFuture {
  std::array<Eigen::Vector2f, kFutureSteps> xy{};
  std::array<Eigen::Vector2f, kFutureSteps> velocity{};
  std::array<std::uint8_t, kFutureSteps> valid{};
};

/// A lane graph cut into polylines of up to map_points_per_polyline points at
/// map_point_spacing_m, built once per graph.
class MapPolylines {
 public:
  MapPolylines(const LaneGraph& graph, const MtrModelConfig& config);
  ~MapPolylines();
  MapPolylines(MapPolylines&&) noexcept;

  std::size_t size() const { return lanes_.size(); }
  const LaneGraph& graph() const { return graph_; }
  /// Polylines whose centre lies within `radius_m` of one of `points`, ascending.
  std::vector<std::uint32_t> near(const std::vector<Eigen::Vector2d>& points, double radius_m) const;

  struct Polyline {
    LaneId lane = kNoId;
    bool holds_lane_end = false;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    double heading_rad = 0.0;
    std::vector<Eigen::Vector2d> points;  ///< Map frame.
  };
  const Polyline& polyline(std::uint32_t i) const { return lanes_[i]; }

 private:
  const LaneGraph& graph_;
  std::vector<Polyline> lanes_;
  struct Index;
  std::unique_ptr<Index> index_;
};

/// The network's input for one scene, row-major. Token t < agents is an agent,
/// t >= agents the polyline t - agents.
struct SceneInputs {
  int agents = 0, polylines = 0, targets = 0, queries = 0;
  int history = kHistorySteps, points_per_polyline = 0, neighbours = 0, target_agents = 0, target_polylines = 0;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  ///< Subtracted from every map position below.
  std::vector<float> agent_points;        ///< agents x history x kAgentFeatures
  std::vector<std::uint8_t> agent_valid;  ///< agents x history
  std::vector<float> map_points;          ///< polylines x points_per_polyline x kMapFeatures
  std::vector<std::uint8_t> map_valid;    ///< polylines x points_per_polyline
  std::vector<float> token_pose;          ///< tokens x 3: x, y (m, from origin), heading (rad)
  std::vector<std::int64_t> token_neighbours;  ///< tokens x neighbours, nearest first (itself), -1 pads
  std::vector<std::int64_t> target_token;      ///< targets: the target's agent token
  std::vector<std::int64_t> target_context_agents;     ///< targets x target_agents, agent tokens, -1 pads
  std::vector<std::int64_t> target_context_polylines;  ///< targets x target_polylines, token indices, -1 pads
  std::vector<float> target_speed_mps;         ///< targets
  std::vector<float> intention_points;         ///< targets x queries x 2, target frame (m)
  std::vector<std::size_t> scene_agent;        ///< agents: index into Scene::agents
  // Labels, filled when futures are given.
  std::vector<float> target_future;            ///< targets x 80 x kFutureFeatures, target frame
  std::vector<std::uint8_t> target_future_valid;
  std::vector<float> agent_future;             ///< agents x 80 x kFutureFeatures, own frame at t
  std::vector<std::uint8_t> agent_future_valid;
  std::int64_t tokens() const { return agents + polylines; }
};

/// The inputs for `targets` (indices into scene.agents, each valid at t) with
/// their intention points (2 x Q, agent frame, the same Q for all). Agents valid
/// at t enter as tokens; with `crop`, only those within agent_radius_m of a
/// target. `futures` (per scene agent, or null) fills the labels.
SceneInputs build_scene_inputs(const MapPolylines& map, const Scene& scene, const std::vector<std::size_t>& targets,
                               const std::vector<const Eigen::Matrix2Xd*>& intention_points, const MtrModelConfig& config,
                               bool crop, const std::vector<AgentFuture>* futures = nullptr);
/// The same without intention points (queries = 0), for a caller that computes
/// them meanwhile; set_intention_points adds them.
SceneInputs build_scene_inputs(const MapPolylines& map, const Scene& scene, const std::vector<std::size_t>& targets,
                               const MtrModelConfig& config, bool crop, const std::vector<AgentFuture>* futures = nullptr);
/// Each target's points (2 x Q, agent frame, the same Q for all), replacing any.
void set_intention_points(SceneInputs& inputs, const std::vector<const Eigen::Matrix2Xd*>& intention_points);

/// MTR's inference selection: indices of at most `modes` candidates, by score
/// descending, skipping any whose endpoint lies within `distance_m` of one
/// already taken; if fewer remain, the highest-scored suppressed ones fill up.
std::vector<int> nms_select(const std::vector<Eigen::Vector2d>& endpoints, const std::vector<double>& scores, int modes,
                            double distance_m);

}  // namespace intentloop
