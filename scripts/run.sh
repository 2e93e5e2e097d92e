#!/usr/bin/env bash
# Quick start: set up, build, and run the main job on the built-in default scenario.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash scripts/build.sh
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
exec build/intentloop demo --out out/demo "$@"
