#!/usr/bin/env bash
# Set up, build and run the whole test suite (ctest).
#   scripts/test.sh              the normal build
#   scripts/test.sh --sanitize   the ASan + UBSan build
#   scripts/test.sh --quick      only the unit tests (ctest -L unit: no SUMO,
#                                torch, DDS or Slurm; well under a minute)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
quick=0
build_args=()
for a in "$@"; do
  if [[ $a == --quick ]]; then quick=1; else build_args+=("$a"); fi
done
bash scripts/build.sh "${build_args[@]}"
build_dir=build
[[ " $* " == *" --sanitize "* ]] && build_dir=build-sanitize
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
# Sanitizer builds: leaks are errors, except the system-library caches listed in cmake/lsan.supp.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$root/cmake/lsan.supp}
labels=()
((quick)) && labels=(-L unit)
ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)" "${labels[@]}"
