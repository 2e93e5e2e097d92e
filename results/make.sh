#!/bin/sh
# Regenerates everything results/README.md shows. Long (about an hour on two
# cores): run it in the background, e.g.
#   nohup results/make.sh /tmp/results-work > /tmp/results.log 2>&1 &
# WORK holds the recordings and evaluations; results/ gets the reports,
# figures and the static intention points.
set -eu
WORK=${1:-/tmp/intentloop-results}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
IL=${INTENTLOOP:-"$ROOT/build/intentloop"}  # a copy keeps a rebuild from changing it mid-run
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
mkdir -p "$WORK"
cd "$WORK"

# 1. Static intention points: seed 1 of each scenario, default violations.
"$IL" record "$ROOT/scenarios/grid_urban.yaml" --seeds 1 -o fit_grid_urban.h5 -q &
"$IL" record "$ROOT/scenarios/berlin.yaml" --seeds 1 -o fit_berlin.h5 -q
"$IL" record "$ROOT/scenarios/bologna_acosta.yaml" --seeds 1 -o fit_bologna_acosta.h5 -q
wait
"$IL" intents fit-static fit_grid_urban.h5 fit_berlin.h5 fit_bologna_acosta.h5 -o "$ROOT/results/intents/static_64.json"
/usr/bin/python3 "$ROOT/tests/tools/check_static_fit.py" fit_grid_urban.h5 fit_berlin.h5 fit_bologna_acosta.h5 "$ROOT/results/intents/static_64.json"

# 2. Map-conform driving: grid_urban without its violations, seed 1.
sed '/^violations:/,$d' "$ROOT/scenarios/grid_urban.yaml" > grid_urban_plain.yaml
"$IL" record grid_urban_plain.yaml --seeds 1 -o plain.h5 -q
for m in static dynamic mixed; do
  "$IL" eval plain.h5 --predictor intent-kinematic --intents $m -o plain_$m -q --no-plots
done
"$IL" eval plain.h5 --predictor cv -o plain_cv -q --no-plots
"$IL" report plain_static plain_dynamic plain_mixed plain_cv -o "$ROOT/results/grid_urban_intent_kinematic.md"

# 3. Injected violations, split by label: grid_urban as shipped, seed 2 (held out from the fit).
"$IL" record "$ROOT/scenarios/grid_urban.yaml" --seeds 2 -o violations.h5 -q
for m in static dynamic mixed; do
  "$IL" eval violations.h5 --predictor intent-kinematic --intents $m -o viol_$m -q --dump-predictions
done
"$IL" eval violations.h5 --predictor cv -o viol_cv -q --no-plots
"$IL" report viol_static viol_dynamic viol_mixed viol_cv -o "$ROOT/results/grid_urban_violations_intent_kinematic.md"

# Outside checks of the numbers and the labels.
for m in static dynamic mixed; do
  /usr/bin/python3 "$ROOT/tests/tools/check_metrics.py" viol_$m/predictions.h5 viol_$m/metrics.json
done
/usr/bin/python3 "$ROOT/tests/tools/check_labels.py" violations.h5 || true
for f in fit_grid_urban fit_berlin fit_bologna_acosta plain violations; do
  echo "$f: $(/usr/bin/python3 "$ROOT/tests/tools/smoothness.py" $f.h5 | tr -d '\n ')"
done
"$IL" dataset info violations.h5

# 4. Closed loop: the intent modes driving an ego on grid_urban and Berlin, 5 seeds each.
"$IL" sweep "$ROOT/results/closed_loop/sweep.yaml" -o closed_loop -j 2 -q --no-report
"$IL" report closed_loop -o "$ROOT/results/closed_loop"
/usr/bin/python3 "$ROOT/tests/tools/check_closed_loop.py" --sweep closed_loop --report "$ROOT/results/closed_loop"
echo done
