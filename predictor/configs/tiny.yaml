# A tiny config for tests: seconds per epoch.
name: tiny
model:
  d_model: 16
  heads: 2
  ffn_multiplier: 2
  encoder_layers: 1
  decoder_layers: 2
  encoder_neighbours: 8
  agent_hidden: 16
  map_hidden: 16
  target_agents: 8
  target_polylines: 32
  query_polylines: 8
train:
  epochs: 2
  targets_per_step: 8
  learning_rate: 0.002
  decay_epochs: []
