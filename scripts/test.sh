#!/usr/bin/env bash
# Set up, build and run the whole test suite (ctest).
#   scripts/test.sh              the normal build
#   scripts/test.sh --sanitize   the ASan + UBSan build
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash scripts/build.sh "$@"
build_dir=build
[[ " $* " == *" --sanitize "* ]] && build_dir=build-sanitize
export SUMO_HOME=${SUMO_HOME:-/usr/share/sumo}
# Sanitizer builds: leaks are errors, except the system-library caches listed in cmake/lsan.supp.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$root/cmake/lsan.supp}
ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)"
