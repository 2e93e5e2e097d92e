name: liveness
scenarios: [../../scenarios/closed_loop/grid_urban_ego.yaml, ../../scenarios/closed_loop/berlin_ego.yaml,
            ../../scenarios/closed_loop/bologna_acosta_ego.yaml]
predictors: [oracle, cv]
seeds: 1-10
