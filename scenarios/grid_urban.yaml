# A busy 5x5 city grid: 100+ vehicles and 50+ pedestrians at once, plus cyclists.
name: grid_urban
network:
  generate: grid
  size: 5
  block_length: 150    # m
  lanes: 2
  junction_type: traffic_light
  sidewalks: true
  bike_lanes: true
  crossings: true
  turnarounds: false
demand:
  vehicle: {period: 1.0, min_distance: 300}
  cyclist: {period: 4.0}
  pedestrian: {period: 3.0}
duration: 600
warmup: 120
step_length: 0.1
sample_every: 1.0
seed: 1
# Injected rule violations at the default rates (scenarios/README.md).
violations:
  illegal_uturn:
  lane_cut:
  offroad:
  speeding:
  red_light:
