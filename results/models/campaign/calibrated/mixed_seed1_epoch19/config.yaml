name: campaign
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
  map_point_spacing_m: 2
  map_radius_m: 90
  agent_radius_m: 60
  target_agents: 32
  target_polylines: 128
  map_center_offset_m: 30
  query_polylines: 16
  position_scale_m: 20
  speed_scale_mps: 10
  anchored_output: true
  output_every_steps: 5
  modes: 6
  nms_distance_m: 2.5
  score_temperature: {vehicle: 0.90242972395778542, cyclist: 0.65998055385669818, pedestrian: 0.79976284618030846}
train:
  epochs: 32
  targets_per_step: 48
  learning_rate: 0.00050000000000000001
  weight_decay: 0.01
  decay_epochs: [20, 27]
  decay_factor: 0.5
  grad_clip_norm: 100
  weight_reg: 1
  weight_vel: 0.5
  weight_cls: 1
  weight_dense: 1
  scene_stride: 1
  seed: 1
  patience: 6
