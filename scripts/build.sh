#!/usr/bin/env bash
# Installs what is missing, configures and builds intentloop.
#   scripts/build.sh              -> build/          (RelWithDebInfo)
#   scripts/build.sh --sanitize   -> build-sanitize/ (ASan + UBSan)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

build_dir=build
cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo)
for arg in "$@"; do
  case "$arg" in
    --sanitize) build_dir=build-sanitize; cmake_args+=(-DINTENTLOOP_SANITIZE=ON -DINTENTLOOP_BUILD_BENCHMARKS=OFF) ;;
    *) echo "build.sh: unknown option '$arg'" >&2; exit 2 ;;
  esac
done

bash scripts/install-deps.sh
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
cmake -S . -B "$build_dir" -G Ninja "${cmake_args[@]}" >/dev/null
cmake --build "$build_dir" --parallel "$(nproc)"
echo "build.sh: built $build_dir/"
