#!/bin/sh
# Scores the training campaign's models (results/models/campaign/<mode>_seed<N>,
# campaign.sh), the adaptive bundle and constant velocity on the test sets
# (recorded here as results/models/train.sh records them, if missing), two
# evaluations at a time, and writes results/models/seed_tables.md and
# seed_findings.json (seed_tables.py). An evaluation is kept while its model
# is unchanged (eval/<name>/model.sha256), so the script resumes, and a run
# still training is scored again once its best epoch moves.
#   nohup results/models/evaluate_campaign.sh /tmp/intentloop-models > /tmp/campaign-eval.log 2>&1 &
#   SETS="grid_urban" ADAPTIVE=results/models/adaptive ...
set -eu
WORK=${1:-/tmp/intentloop-models}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
IL=${INTENTLOOP:-"$ROOT/build/intentloop"}
STRIDE=${STRIDE:-4}  # every 4th scene (one every 4 s) of each test run
SETS=${SETS:-"grid_urban berlin acosta pasubio"}
ADAPTIVE=${ADAPTIVE:-"$ROOT/results/models/adaptive"}
CAMPAIGN="$ROOT/results/models/campaign"
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
mkdir -p "$WORK/eval"
cd "$WORK"

scenario_of() {
  case "$1" in
    grid_urban) echo grid_urban.yaml ;;
    berlin) echo training/berlin.yaml ;;
    acosta) echo training/bologna_acosta.yaml ;;
    pasubio) echo training/bologna_pasubio.yaml ;;
    *) echo "evaluate_campaign.sh: unknown test set '$1'" >&2; exit 2 ;;
  esac
}
for set in $SETS; do
  [ -f "test_$set.h5" ] || "$IL" record -q "$ROOT/scenarios/$(scenario_of "$set")" --seeds 21 -o "test_$set.h5"
done

# Lines of "dataset out-dir model-file predictor intents" for the evaluations
# whose model changed since they ran (or that never ran).
stale() {  # name model_file
  [ -f "eval/$1/metrics.json" ] && [ -f "eval/$1/model.sha256" ] &&
    [ "$(sha256sum < "$2")" = "$(cat "eval/$1/model.sha256")" ] && return 1
  return 0
}
jobs_list() {
  for set in $SETS; do
    for dir in "$CAMPAIGN"/*_seed*; do
      [ -f "$dir/model.pt" ] || continue
      run=$(basename "$dir")
      stale "${set}_$run" "$dir/model.pt" && echo "test_$set.h5 eval/${set}_$run $dir/model.pt $dir ${run%_seed*}"
    done
    stale "${set}_adaptive" "$ADAPTIVE/adaptive.yaml" && echo "test_$set.h5 eval/${set}_adaptive $ADAPTIVE/adaptive.yaml $ADAPTIVE adaptive"
    [ -f "eval/${set}_cv/metrics.json" ] || echo "test_$set.h5 eval/${set}_cv /dev/null cv static"
  done
}
jobs_list | xargs -P 2 -L 1 sh -c '
  "$0" eval "$1" -o "$2" --scene-stride '"$STRIDE"' -q --no-plots --predictor "$4" --intents "$5" &&
  sha256sum < "$3" > "$2/model.sha256"' "$IL"
/usr/bin/python3 "$ROOT/results/models/seed_tables.py" eval "$ROOT/results/models"
