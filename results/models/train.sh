#!/bin/sh
# Records the training, validation and test data and trains the default config
# in all three intent modes (results/models/README.md). The three trainings run
# at once, one torch thread each, so every mode gets the same share of the
# machine and the same wall-clock budget.
#   nohup results/models/train.sh /tmp/intentloop-models > /tmp/models.log 2>&1 &
set -eu
WORK=${1:-/tmp/intentloop-models}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
IL=${INTENTLOOP:-"$ROOT/build/intentloop"}  # a copy keeps a rebuild from changing it mid-run
MINUTES=${MINUTES:-55}
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
mkdir -p "$WORK"
cd "$WORK"

# Training: two seeds of a grid and two real nets, every violation type at its default rate.
[ -f train_grid_urban.h5 ] || "$IL" record -q "$ROOT/scenarios/grid_urban.yaml" --seeds 1-2 -o train_grid_urban.h5
[ -f train_berlin.h5 ] || "$IL" record -q "$ROOT/scenarios/training/berlin.yaml" --seeds 1-2 -o train_berlin.h5
[ -f train_acosta.h5 ] || "$IL" record -q "$ROOT/scenarios/training/bologna_acosta.yaml" --seeds 1-2 -o train_acosta.h5
# Validation (model selection by mAP): a held-out grid seed.
[ -f val_grid_urban.h5 ] || "$IL" record -q "$ROOT/scenarios/grid_urban.yaml" --seeds 11 --duration 300 -o val_grid_urban.h5
# Test: held-out seeds of the training scenarios, and Bologna Pasubio, a net no model saw.
[ -f test_grid_urban.h5 ] || "$IL" record -q "$ROOT/scenarios/grid_urban.yaml" --seeds 21 -o test_grid_urban.h5
[ -f test_berlin.h5 ] || "$IL" record -q "$ROOT/scenarios/training/berlin.yaml" --seeds 21 -o test_berlin.h5
[ -f test_acosta.h5 ] || "$IL" record -q "$ROOT/scenarios/training/bologna_acosta.yaml" --seeds 21 -o test_acosta.h5
[ -f test_pasubio.h5 ] || "$IL" record -q "$ROOT/scenarios/training/bologna_pasubio.yaml" --seeds 21 -o test_pasubio.h5

for m in static dynamic mixed; do
  "$IL" train --config "$ROOT/predictor/configs/default.yaml" --intents $m \
    --train train_grid_urban.h5 train_berlin.h5 train_acosta.h5 --val val_grid_urban.h5 \
    --threads 1 --minutes "$MINUTES" -o "model_$m" > "train_$m.log" 2>&1 &
done
wait
for m in static dynamic mixed; do
  mkdir -p "$ROOT/results/models/$m"
  cp "model_$m/model.pt" "model_$m/train_log.jsonl" "model_$m/training.json" "model_$m/config.yaml" "$ROOT/results/models/$m/"
done
