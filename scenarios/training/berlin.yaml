# Training data: the Berlin net of scenarios/berlin.yaml with every violation
# type injected at its default rate (results/models/README.md).
name: berlin_violations
network:
  file: $SUMO_HOME/tools/game/DRT/osm.net.xml
demand:
  vehicle: {period: 1.0, min_distance: 300}
  cyclist: {period: 6.0}
  pedestrian: {period: 3.0}
duration: 600
warmup: 60
step_length: 0.1
sample_every: 1.0
seed: 1
violations:
  illegal_uturn:
  lane_cut:
  offroad:
  speeding:
  red_light:
