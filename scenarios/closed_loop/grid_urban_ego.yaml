# grid_urban (a busy 5x5 city grid) with an ego our planner drives six blocks
# north then east, and a car that overtakes it and cuts in.
name: grid_urban_ego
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
duration: 360      # s: 235 s for the ego, over 1.5 x what SUMO's own driver takes for the route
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
ego:
  route: [A0A1, A1A2, A2A3, A3B3, B3C3, C3D3]   # 900 m
  depart: 125                 # s, after the warm-up
  events:
    cut_in: {min_gap: 2, max_gap: 25}
