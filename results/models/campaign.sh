#!/bin/sh
# The training campaign (issue 33; results/models/README.md): the three intent
# modes x two training seeds, predictor/configs/campaign.yaml (early stopping),
# on data recorded by this build (dataset schema 7). Two trainings run at
# once, one torch thread each. Every run writes into
# results/models/campaign/<mode>_seed<N>/ (model.pt: the best epoch;
# checkpoint.pt: where to resume) and resumes from there, so a campaign that
# a sitting cuts short goes on when the script is started again: commit that
# folder before you stop. The data are recorded into WORK if missing, by the
# recorder of DATA_COMMIT (built once in WORK/data-src): the campaign began on
# those recordings, and later changes to the ground truth (issue 32's) must not
# change a run's data half way through its epochs. Same seed, same bytes.
#   nohup results/models/campaign.sh /tmp/intentloop-campaign > /tmp/campaign.log 2>&1 &
#   MINUTES=50 ...   stops each run after the epoch that passes 50 minutes
set -eu
WORK=${1:-/tmp/intentloop-campaign}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BUILD=${BUILD:-"$ROOT/build"}
MINUTES=${MINUTES:-0}
JOBS=${JOBS-"mixed:1 dynamic:1 static:1 mixed:2 dynamic:2 static:2"}  # JOBS= (empty): record the data only
OUT="$ROOT/results/models/campaign"
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
mkdir -p "$WORK" "$OUT"
# A copy of the programs and our libraries: a rebuild while the campaign runs
# does not change them (their run paths are relative: $ORIGIN).
rm -rf "$WORK/bin" && mkdir -p "$WORK/bin"
cp -r "$BUILD/intentloop" "$BUILD/libexec" "$BUILD/lib" "$WORK/bin/"
IL="$WORK/bin/intentloop"
DATA_COMMIT=${DATA_COMMIT:-0f176b2f4634f8d306dcea2574bec1da17562123}  # the recorder the campaign's data came from
cd "$WORK"

# The pinned recorder and its scenarios, built on first need.
recorder() {
  SRC="$WORK/data-src"
  if [ ! -x "$SRC/build/intentloop" ]; then
    rm -rf "$SRC"
    git -C "$ROOT" worktree prune
    git -C "$ROOT" worktree add --detach "$SRC" "$DATA_COMMIT" >&2
    cmake -S "$SRC" -B "$SRC/build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DINTENTLOOP_BUILD_BENCHMARKS=OFF >/dev/null
    cmake --build "$SRC/build" --target intentloop intentloop-core >&2
  fi
}

record() {  # file scenario seeds [duration]
  [ -f "$1" ] && return 0
  recorder
  if [ -n "${4:-}" ]; then "$SRC/build/intentloop" record -q "$SRC/scenarios/$2" --seeds "$3" --duration "$4" -o "${1%.h5}.part.h5"
  else "$SRC/build/intentloop" record -q "$SRC/scenarios/$2" --seeds "$3" -o "${1%.h5}.part.h5"; fi
  mv "${1%.h5}.part.h5" "$1"
}
record train_grid_urban.h5 grid_urban.yaml 1-2
record train_berlin.h5 training/berlin.yaml 1-2
record train_acosta.h5 training/bologna_acosta.yaml 1-2
record val_grid_urban.h5 grid_urban.yaml 11 300

train_one() {  # mode seed
  "$IL" train --config "$ROOT/predictor/configs/campaign.yaml" --intents "$1" --seed "$2" \
    --train train_grid_urban.h5 train_berlin.h5 train_acosta.h5 --val val_grid_urban.h5 \
    --threads 1 --minutes "$MINUTES" -q -o "$OUT/$1_seed$2" > "train_$1_seed$2.log" 2>&1
  rm -f "$OUT/$1_seed$2/last.pt"  # the checkpoint holds the same weights; only model.pt and checkpoint.pt are kept
  echo "campaign: $1 seed $2: $(tail -n 1 "train_$1_seed$2.log")"
}

# Two lanes, each a queue: JOBS dealt alternately to them, so a run that
# stops early frees its core for the next in its lane at once.
lane() {
  for job in "$@"; do train_one "${job%%:*}" "${job##*:}"; done
}
set -- $JOBS
first="" second=""
i=0
for job in "$@"; do
  if [ $((i % 2)) -eq 0 ]; then first="$first $job"; else second="$second $job"; fi
  i=$((i + 1))
done
lane $first &
lane $second &
wait
