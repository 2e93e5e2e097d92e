# The closed-loop comparison in results/closed_loop/ (see results/README.md):
#   build/intentloop sweep results/closed_loop/sweep.yaml -o out/results-closed-loop -j 2
#   build/intentloop report out/results-closed-loop -o results/closed_loop
name: results
scenarios:
  - ../../scenarios/closed_loop/grid_urban_ego.yaml
  - ../../scenarios/closed_loop/berlin_ego.yaml
predictors:
  - intent-kinematic: [static, dynamic, mixed]
  - cv
  - none
  - oracle
  - ../models/static     # the trained MTR-style models (results/models/), each in its trained mode
  - ../models/dynamic
  - ../models/mixed
violation_scales: [1.0]
seeds: 1-5
