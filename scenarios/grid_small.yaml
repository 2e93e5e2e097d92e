# The default for demos and tests: a 3x3 grid, a few seconds to run.
name: grid_small
network:
  generate: grid
  size: 3              # junctions per direction
  block_length: 100    # m
  lanes: 2
  junction_type: traffic_light
  sidewalks: true
  bike_lanes: true
  crossings: true
  turnarounds: false
demand:
  vehicle: {period: 1.5}      # s between departures (randomTrips --period)
  cyclist: {period: 8.0}
  pedestrian: {period: 4.0}
duration: 60       # s simulated
warmup: 10         # s before the first sample
step_length: 0.1   # s
sample_every: 1.0  # s
seed: 1
violations:        # injected, labelled rule violations (sim/traffic/violations/VIOLATIONS.md); rates raised for a short demo
  illegal_uturn: {fraction: 0.2}
  lane_cut: {fraction: 0.1}
  offroad: {fraction: 0.1}
  speeding: {fraction: 0.1}
  red_light: {fraction: 0.1}
