#!/bin/sh
# Scores the three trained models and the baselines on the test sets that
# results/models/train.sh recorded (two evaluations at a time), and writes
# results/models/tables.md, deviation_curve.png and findings.json (tables.py).
#   nohup results/models/evaluate.sh /tmp/intentloop-models > /tmp/models-eval.log 2>&1 &
set -eu
WORK=${1:-/tmp/intentloop-models}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
IL=${INTENTLOOP:-"$ROOT/build/intentloop"}
STRIDE=${STRIDE:-4}  # every 4th scene (one every 4 s) of each test run
SETS=${SETS:-"grid_urban berlin acosta pasubio"}
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
cd "$WORK"
mkdir -p eval
{
  for set in $SETS; do
    for m in static dynamic mixed; do
      echo "test_$set.h5 eval/${set}_mtr_$m --predictor $ROOT/results/models/$m --intents $m"
      echo "test_$set.h5 eval/${set}_ik_$m --predictor intent-kinematic --intents $m"
    done
    echo "test_$set.h5 eval/${set}_cv --predictor cv --intents static"
  done
} | xargs -P 2 -L 1 sh -c '"$0" eval "$1" -o "$2" --scene-stride '"$STRIDE"' -q --no-plots "$3" "$4" "$5" "$6"' "$IL"
/usr/bin/python3 "$ROOT/results/models/tables.py" eval "$ROOT/results/models"
