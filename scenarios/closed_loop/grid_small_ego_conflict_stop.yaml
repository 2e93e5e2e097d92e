# grid_small_ego.yaml with the first planner, conflict-stop (sim/ego/EGO.md):
# every mode with p >= p_min whose box meets the 8 s plan makes it stop.
# For comparison with the default proposal planner (scenarios/sweeps/planners.yaml).
name: grid_small_ego_conflict_stop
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
  vehicle: {period: 1.5}      # s between departures
  cyclist: {period: 8.0}
  pedestrian: {period: 4.0}
duration: 120      # s simulated
warmup: 10         # s
step_length: 0.1   # s
sample_every: 1.0  # s
seed: 1
violations:
  illegal_uturn: {fraction: 0.2}
  lane_cut: {fraction: 0.1}
  red_light: {fraction: 0.1}
ego:
  route: [A0A1, A1A2, A2B2]   # edges (netgenerate's grid names: column letter, row digit)
  depart: 15                  # s
  vclass: passenger
  planner:                    # sim/ego/planner.hpp; every key has a unit
    kind: conflict-stop
    max_accel: 1.5            # m/s^2
    comfortable_decel: 2.0    # m/s^2
    time_headway: 1.5         # s
    min_gap: 2.0              # m
    conflict_margin: 0.5      # m
    p_min: 0.1
    max_decel: 6.0            # m/s^2
    max_jerk: 8.0             # m/s^3
    stop_buffer: 2.0          # m
  events:                     # stress events aimed at the ego (sim/ego/EGO.md)
    cut_in: {min_gap: 2, max_gap: 25}   # m ahead, bumper to bumper: a car beside the ego cuts into its lane
    oncoming_uturn: {min_distance: 25, max_distance: 70}   # m ahead: an oncoming car U-turns across the ego's path
    red_light_runner: {min_distance: 10, max_distance: 50} # m to the ego's green stop line: a crossing car runs its red
    jaywalker: {distance: 30, after: 40}   # m ahead, s: a pedestrian steps out mid-block and walks across the ego's lane
