#!/usr/bin/env bash
# Builds the libFuzzer harnesses with Debian's clang against an existing build
# (scripts/build.sh makes build/) and runs each on its corpus.
#   tests/fuzz/run.sh                  10 s each (what CI runs)
#   tests/fuzz/run.sh --runs 1000000   a million executions each (the benchmark)
#   tests/fuzz/run.sh --only net,messages   some harnesses: net, scenario, messages, dataset, dataset_fields
# Corpora: build/fuzz/corpus/<harness>, seeded from the shipped files each run.
# Exits non-zero on the first finding; its reproducer is in build/fuzz/.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
build=${BUILD:-$root/build}
limit=(-max_total_time=10)
only=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --runs) limit=(-runs="$2"); shift 2 ;;
    --seconds) limit=(-max_total_time="$2"); shift 2 ;;
    --only) only=$2; shift 2 ;;
    *) echo "run.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
[[ -x $build/intentloop ]] || { echo "run.sh: no build in $build (run scripts/build.sh)" >&2; exit 2; }
out=$build/fuzz
mkdir -p "$out"
cd "$root"
flags=(-std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -I"$root" -I"$build/bridge" -I/usr/include/eigen3 -I/usr/include/hdf5/serial -Wno-deprecated)
ours=(-L"$build/lib" -lintentloop_predictor -lintentloop_common -Wl,-rpath,"$build/lib")
heavy=("$build/sim/libsim.a" "$build/bridge/libbridge.a" "${ours[@]}" -L/usr/lib/x86_64-linux-gnu/hdf5/serial -lhdf5
       -lyaml-cpp -lpugixml -lddsc -lsumocpp -ltracicpp -lcairo)

build_one() {  # name sources... -- libs...
  local name=$1; shift
  local sources=() libs=()
  while [[ $1 != -- ]]; do sources+=("$1"); shift; done; shift
  libs=("$@")
  if [[ ! -x $out/fuzz_$name || -n $(find "${sources[@]}" -newer "$out/fuzz_$name" | head -1) ]]; then
    echo "fuzz: building fuzz_$name"
    clang++ "${flags[@]}" -x c++ "${sources[@]}" -x none "${libs[@]}" -o "$out/fuzz_$name"
  fi
}

seed() {  # name files...
  local dir=$out/corpus/$1; shift
  mkdir -p "$dir"
  for f in "$@"; do [[ -f $f ]] && cp "$f" "$dir/seed-$(basename "$f")"; done
  return 0
}

run_one() {  # name
  mkdir -p "$out/corpus/$1"
  echo "fuzz: fuzz_$1 ${limit[*]}"
  local log=$out/fuzz_$1.log
  if ! (cd "$out" && ASAN_OPTIONS=allocator_may_return_null=1:detect_leaks=1 "./fuzz_$1" "${limit[@]}" -rss_limit_mb=4096 \
          -max_len=262144 -print_final_stats=1 -artifact_prefix="fuzz_$1-" "corpus/$1" > "$log" 2>&1); then
    tail -n 40 "$log" >&2
    echo "fuzz: fuzz_$1 found something (log $log; the reproducer is in $out)" >&2
    exit 1
  fi
  grep -E "^Done|stat::number_of_executed_units" "$log"
}

want() { [[ -z $only || ",$only," == *",$1,"* ]]; }

if want net; then
  build_one net tests/fuzz/fuzz_net.cpp bridge/sumo/sumo_net.cpp bridge/sumo/xml_scanner.cpp -- "${ours[@]}"
  seed net /usr/share/sumo/tools/game/ramp/ramp.net.xml /usr/share/sumo/tools/game/corridor/corridor.net.xml \
    /usr/share/sumo/tools/game/highway/highway.net.xml
  run_one net
fi
if want scenario; then
  build_one scenario tests/fuzz/fuzz_scenario.cpp sim/scenario/scenario.cpp -- "${heavy[@]}"
  seed scenario scenarios/*.yaml scenarios/*/*.yaml
  run_one scenario
fi
if want messages; then
  build_one messages tests/fuzz/fuzz_messages.cpp bridge/dds/messages.cpp "$build/bridge/wire.c" -- "${ours[@]}" -lddsc
  run_one messages
fi
if want dataset; then
  build_one dataset tests/fuzz/fuzz_dataset.cpp bridge/data/dataset.cpp bridge/data/state_tracks.cpp bridge/data/violation_label.cpp -- "${heavy[@]}"
  seed dataset tests/data/fuzz/tiny.h5
  run_one dataset
fi
if want dataset_fields; then
  build_one dataset_fields tests/fuzz/fuzz_dataset_fields.cpp bridge/data/dataset.cpp bridge/data/state_tracks.cpp \
    bridge/data/violation_label.cpp -- "${heavy[@]}"
  # The corpus is edit scripts, not files: the bases are the recordings. The
  # scripts of earlier runs are kept in the tree, so a run goes on from them.
  tar -C "$out/corpus" -xzf tests/fuzz/corpus/dataset_fields.tar.gz
  bases=$(printf '%s:' "$root"/tests/data/fuzz/*.h5)
  INTENTLOOP_FUZZ_BASES=$bases run_one dataset_fields
fi
