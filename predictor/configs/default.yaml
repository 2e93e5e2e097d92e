# The default MTR-style config: trains to a useful model in about 45 minutes
# per intent mode on 2 CPU cores (predictor/model/MODEL.md says what each value does
# and where it departs from MTR's).
name: default
model:
  d_model: 64
  heads: 4
  ffn_multiplier: 2
  encoder_layers: 2
  decoder_layers: 2
  encoder_neighbours: 16
  agent_hidden: 64
  map_hidden: 32
  map_points_per_polyline: 10
  map_point_spacing_m: 2.0
  map_radius_m: 90.0
  agent_radius_m: 60.0
  target_agents: 32
  target_polylines: 128
  map_center_offset_m: 30.0
  query_polylines: 16
  position_scale_m: 20.0
  speed_scale_mps: 10.0
  anchored_output: true
  output_every_steps: 5
  modes: 6
  nms_distance_m: 2.5
train:
  epochs: 6
  targets_per_step: 48
  learning_rate: 0.0005
  weight_decay: 0.01
  decay_epochs: [4, 5]
  decay_factor: 0.5
  grad_clip_norm: 100.0
  weight_reg: 1.0
  weight_vel: 0.5
  weight_cls: 1.0
  weight_dense: 1.0
  scene_stride: 2
  seed: 1
