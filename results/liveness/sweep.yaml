name: liveness
scenarios: [../../scenarios/closed_loop/grid_urban_ego.yaml, ../../scenarios/closed_loop/berlin_ego.yaml]
predictors: [cv, none]
seeds: 1-10
