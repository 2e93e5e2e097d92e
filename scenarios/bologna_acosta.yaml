# Bologna, Andrea Costa: the real-world net that ships with SUMO, with
# sidewalks, crossings and opposite lanes added by netconvert.
name: bologna_acosta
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
duration: 300
warmup: 60
step_length: 0.1
sample_every: 1.0
seed: 1
