# The Berlin OSM net that ships with SUMO (tools/game/DRT).
name: berlin
network:
  file: $SUMO_HOME/tools/game/DRT/osm.net.xml
demand:
  vehicle: {period: 1.0, min_distance: 300}
  cyclist: {period: 6.0}
  pedestrian: {period: 3.0}
duration: 300
warmup: 60
step_length: 0.1
sample_every: 1.0
seed: 1
