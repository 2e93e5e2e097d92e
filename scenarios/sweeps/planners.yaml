# The two planners side by side on grid_small with an ego (sim/ego/EGO.md):
# the proposal planner (pdm, the default) and the first one (conflict-stop),
# each on the same predictions and seeds; progress against the expert.
name: planners
scenarios: [../closed_loop/grid_small_ego.yaml, ../closed_loop/grid_small_ego_conflict_stop.yaml]
predictors:
  - ../../results/models/mixed    # the trained MTR-style model with mixed intention points
  - intent-kinematic: [mixed]
  - cv
  - none               # reacts only to the current state
  - oracle             # sees the future SUMO is about to produce
violation_scales: [1.0]
seeds: 1-3
