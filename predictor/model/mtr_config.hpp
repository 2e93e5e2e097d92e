#pragma once
// Every size and constant of the MTR-style model and its training, by name.
// Read from predictor/configs/*.yaml; predictor/model/MODEL.md says what each does.

#include <array>
#include <filesystem>
#include <string>
#include <vector>

namespace intentloop {

struct MtrModelConfig {
  int d_model = 64;             ///< Token and query width.
  int heads = 4;
  int ffn_multiplier = 4;       ///< FFN width = d_model x this.
  int encoder_layers = 2;
  int decoder_layers = 2;
  int encoder_neighbours = 16;  ///< Local attention: the k nearest tokens (itself included).
  int agent_hidden = 64;        ///< PointNet widths.
  int map_hidden = 64;
  int map_points_per_polyline = 10;
  double map_point_spacing_m = 2.0;  ///< Lane centrelines resampled at this spacing.
  double map_radius_m = 90.0;        ///< Polylines within this of some target enter the scene encoding.
  double agent_radius_m = 60.0;      ///< Likewise agents (training crops; inference keeps every agent).
  int target_agents = 32;            ///< Agent tokens a target's decoder sees (nearest).
  int target_polylines = 128;        ///< Map candidates per target, nearest to map_center_offset_m ahead.
  double map_center_offset_m = 30.0; ///< MTR's CENTER_OFFSET_OF_MAP.
  int query_polylines = 16;          ///< Dynamic map collection: per query, nearest to its predicted path.
  double position_scale_m = 20.0;    ///< Positions enter MLPs divided by this.
  double speed_scale_mps = 10.0;
  bool anchored_output = true;       ///< Each query's path is an offset from a path to its intention point.
  int output_every_steps = 5;        ///< The head predicts every n-th 10 Hz step; the rest is interpolated (divides 80).
  int modes = 6;                     ///< After NMS.
  double nms_distance_m = 2.5;
  /// Per class (AgentClass order: vehicle, cyclist, pedestrian), the
  /// temperature on the chosen modes' scores: s^(1/T), renormalised. 1: as
  /// trained; fitted on validation data by `intentloop calibrate`. Monotone
  /// within an agent, so NMS and each agent's ranking are unchanged.
  std::array<double, 3> score_temperature{1.0, 1.0, 1.0};
};

struct MtrTrainConfig {
  int epochs = 6;
  int targets_per_step = 48;         ///< A step: one scene, this many nearby targets decoded against one encoding.
  double learning_rate = 5e-4;
  double weight_decay = 0.01;
  std::vector<int> decay_epochs{4, 5};  ///< Step decay: the rate halves at these epochs.
  double decay_factor = 0.5;
  double grad_clip_norm = 10.0;
  double weight_reg = 1.0;  ///< MTR's LOSS_WEIGHTS.
  double weight_vel = 0.5;
  double weight_cls = 1.0;
  double weight_dense = 1.0;
  int scene_stride = 1;     ///< Use every n-th scene of the training data.
  std::uint64_t seed = 1;   ///< Initial weights and the scene order (`train --seed` overrides it).
  int patience = 0;         ///< Stop after this many epochs without a better validation mAP; 0: run every epoch.
};

struct MtrConfig {
  std::string name = "default";
  MtrModelConfig model;
  MtrTrainConfig train;
};

/// Reads a config; unknown keys and bad values are errors naming the file, key and line.
MtrConfig load_mtr_config(const std::filesystem::path& path);
/// YAML of every value (stored beside the weights).
std::string to_yaml(const MtrConfig& config);
MtrConfig parse_mtr_config(const std::string& yaml, const std::string& source);

}  // namespace intentloop
