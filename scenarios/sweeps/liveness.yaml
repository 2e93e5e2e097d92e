# Issue 37's liveness check: the default planner (pdm) with an ego on the
# three real-size nets, ten seeds each; SUMO's own driver (the expert arm,
# run beside every scenario) is the reference for progress and arrival.
#   intentloop sweep scenarios/sweeps/liveness.yaml -o DIR -j 2
name: liveness
scenarios: [../closed_loop/grid_urban_ego.yaml, ../closed_loop/berlin_ego.yaml, ../closed_loop/bologna_acosta_ego.yaml]
predictors:
  - cv
  - oracle             # sees the future SUMO is about to produce
violation_scales: [1.0]
seeds: 1-10
