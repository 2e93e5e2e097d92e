# The README's main job: the three intent modes against the two references on
# grid_small with an ego, a few minutes on 2 cores (sim/sweep/SWEEP.md).
name: quick
scenarios: [../closed_loop/grid_small_ego.yaml]   # relative to this file
predictors:
  - ../../results/models/static    # the trained MTR-style models, each with the points it was trained with
  - ../../results/models/dynamic
  - ../../results/models/mixed
  - intent-kinematic: [static, dynamic, mixed]
  - cv
  - none               # reacts only to the current state
  - oracle             # sees the future SUMO is about to produce (the progress reference)
violation_scales: [1.0]   # x the scenario's violation rates
seeds: 1-3
