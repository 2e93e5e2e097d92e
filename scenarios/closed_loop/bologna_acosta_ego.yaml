# Bologna, Andrea Costa (scenarios/bologna_acosta.yaml) with an ego routed by
# SUMO about 990 m across the district, west to east, among injected violators.
name: bologna_acosta_ego
network:
  file: $SUMO_HOME/tools/sumolib/scenario/scenarios/RealWorld/acosta/acosta_buslanes.net.xml
  enrich:
    sidewalks: true
    crossings: true
    opposites: true
demand:
  vehicle: {period: 1.0}
  cyclist: {period: 8.0}
  pedestrian: {period: 4.0}
duration: 330          # s: 260 s for the ego, over 1.5 x what SUMO's own driver takes for the route
warmup: 60
step_length: 0.1
sample_every: 1.0
seed: 1
violations:
  illegal_uturn:
  lane_cut:
  red_light:
ego:
  from: "77cd"                # edges of the net; SUMO routes between them
  to: "46"
  depart: 70                  # s, after the warm-up
