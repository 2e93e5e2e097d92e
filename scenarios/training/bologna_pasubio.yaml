# Held out of all training: Bologna (Pasubio), the net no model has seen, with
# every violation type at its default rate (results/models/README.md).
name: bologna_pasubio_violations
network:
  file: $SUMO_HOME/tools/sumolib/scenario/scenarios/RealWorld/pasubio/pasubio_buslanes.net.xml
  enrich:
    sidewalks: true
    crossings: true
    opposites: true
demand:
  vehicle: {period: 1.0}
  cyclist: {period: 8.0}
  pedestrian: {period: 4.0}
duration: 300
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
