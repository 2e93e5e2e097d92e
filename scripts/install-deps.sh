#!/usr/bin/env bash
# Installs the Debian 12 packages intentloop needs. Idempotent: apt runs only
# when something is missing, so a second call costs a dpkg query and nothing else.
set -euo pipefail

packages=(
  build-essential cmake pkg-config ninja-build
  sumo sumo-tools
  cyclonedds-dev cyclonedds-tools libddsc0debian
  # DDS Security: openssl makes the CA, certificates and signed policies; the
  # isolation test puts two "hosts" in network namespaces (ip netns).
  openssl iproute2
  # The parsers' fuzzers (tests/fuzz/): clang with libFuzzer.
  clang libclang-rt-14-dev
  libeigen3-dev libpugixml-dev libnanoflann-dev libyaml-cpp-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  libhdf5-dev libcairo2-dev
  # Closed-loop replays: cairo draws the frames, ffmpeg encodes them.
  ffmpeg
  # libtorch links libblas.so.3; without OpenBLAS (OpenMP build, to match torch's
  # OpenMP) it falls back to the reference BLAS and runs 7-10x slower.
  libtorch-dev libopenblas0-openmp
  # Sweeps as Slurm job arrays; the tests start a one-node cluster on localhost.
  slurm-wlm munge
  # Debian's python3 packages, for plots, the sumolib benchmark and cross-checks.
  python3 python3-numpy python3-matplotlib python3-sklearn python3-h5py
  # Python predictors (predictor/python/): an embedded interpreter, by pybind11.
  pybind11-dev python3-dev
  # The PyTorch example predictor (predictor/python/examples/torch_mlp.py).
  python3-torch
  # WOMD's Scenario protos (bridge/womd/): protoc and the C++ runtime; the tests read them back in Python.
  protobuf-compiler libprotobuf-dev python3-protobuf
)

missing=()
for p in "${packages[@]}"; do
  # dpkg-query prints "install ok installed" only for fully installed packages.
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$p")
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
[[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
