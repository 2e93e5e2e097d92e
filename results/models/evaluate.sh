#!/bin/sh
# Scores the three trained models and the baselines on the test sets that
# results/models/train.sh recorded, and writes results/models/README.md's
# tables and figures (results/models/tables.py).
#   nohup results/models/evaluate.sh /tmp/intentloop-models > /tmp/models-eval.log 2>&1 &
set -eu
WORK=${1:-/tmp/intentloop-models}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
IL=${INTENTLOOP:-"$ROOT/build/intentloop"}
STRIDE=${STRIDE:-4}  # every 4th scene (one every 4 s) of each test run
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
cd "$WORK"
mkdir -p eval
for set in grid_urban berlin acosta pasubio; do
  data="test_$set.h5"
  for m in static dynamic mixed; do
    "$IL" eval "$data" --predictor "$ROOT/results/models/$m" --intents $m --scene-stride "$STRIDE" --threads 1 -q --no-plots \
      -o "eval/${set}_mtr_$m" &
    "$IL" eval "$data" --predictor intent-kinematic --intents $m --scene-stride "$STRIDE" -q --no-plots -o "eval/${set}_ik_$m"
    wait
  done
  "$IL" eval "$data" --predictor cv --scene-stride "$STRIDE" -q --no-plots -o "eval/${set}_cv"
done
/usr/bin/python3 "$ROOT/results/models/tables.py" eval "$ROOT/results/models"
