# Berlin (SUMO's DRT net, OpenStreetMap) with an ego routed by SUMO across the city centre.
name: berlin_ego
network:
  file: $SUMO_HOME/tools/game/DRT/osm.net.xml
demand:
  vehicle: {period: 1.0, min_distance: 300}
  cyclist: {period: 6.0}
  pedestrian: {period: 3.0}
duration: 240
warmup: 60
step_length: 0.1
sample_every: 1.0
seed: 1
violations:
  illegal_uturn:
  lane_cut:
  red_light:
ego:
  from: "142575674#0"         # edges of the net; SUMO routes between them
  to: "52081116#6"
  depart: 70                  # s, after the warm-up
