#!/usr/bin/env bash
# Quick start: set up, build, and run the main job, the quick closed-loop sweep
# (out/quick/). `scripts/run.sh demo` runs the open-loop demo instead (out/demo/).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash scripts/build.sh
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
if [[ "${1:-}" == "demo" ]]; then
  shift
  exec build/intentloop demo --out out/demo "$@"
fi
exec build/intentloop sweep scenarios/sweeps/quick.yaml -o out/quick -j "$(nproc)" --replays "$@"
