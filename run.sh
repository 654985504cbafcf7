#!/usr/bin/env bash
# lipbench's commands (README):
#   ./run.sh demo       install what is missing, build lipbench, run the main job on the embedded dataset
#   ./run.sh test       install what is missing (and, when apt can, TEST_PACKAGES: Slurm, Dask), build
#                       everything, run the whole normal suite (ctest)
#   ./run.sh sanitize   install what is missing, build the parsers, metrics, runner and CLI with
#                       AddressSanitizer + UndefinedBehaviorSanitizer (-O1, tree build-asan, no renderer)
#                       and run their tests there (SANITIZE_TARGETS): the code that reads other
#                       people's files runs sanitized in CI (.ci/run runs `test`, then `sanitize`)
#   ./run.sh build      install what is missing and build only
# Environment: LIPBENCH_WERROR=1 builds with -Werror (CI); BUILD_DIR (default build);
#              LIPBENCH_SANITIZE=all: `sanitize` builds and runs every test target instead of SANITIZE_TARGETS.
# Before `sanitize` was a command of its own, `test` ran the sanitized pass too: `test --no-sanitize` and
# LIPBENCH_SANITIZE=0 (which skipped it) are still accepted and change nothing.
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)

# The one list of Debian packages lipbench needs (build, tests, fixtures, rendering).
PACKAGES=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libopenmesh-dev libhdf5-dev zlib1g-dev libsndfile1-dev libsamplerate0-dev
  libopencv-dev libvtk9-dev mpi-default-dev nlohmann-json3-dev catch2 libcli11-dev
  libopenblas-dev libespeak-ng-dev espeak-ng-data libbenchmark-dev xvfb
  python3 python3-numpy python3-h5py python3-torch python3-yaml
  python3-dev pybind11-dev python3-pybind11 python3-pytest
  # FFmpeg's libraries: `plot video` encodes H.264 + AAC with them in-process (reports/video_encode.cpp)
  libavformat-dev libavcodec-dev libswscale-dev
  # libcrypto.so.3, loaded at run time for SHA-256 (core/sha256.cpp; without it, the slower built-in code)
  libssl3
  # three.js r111, inlined into report.html's interactive viewer (reports/viewer.hpp; without it, a note)
  libjs-three
)
# Packages only some tests need (tests/CMakeLists.txt): the Slurm tests (label slurm) start a
# single-node Slurm from slurm-wlm and munge, the Dask test (tests/python/test_dask.py) runs
# python3-distributed, the viewer's browser test (label browser) drives headless chromium. `test`
# installs them too, each on its own, and goes on without the ones that cannot be installed: their
# tests then report themselves skipped (ctest "Skipped", pytest "s").
TEST_PACKAGES=(slurm-wlm munge python3-distributed
  chromium)  # the browser test of report.html's viewer (tests/browser/)

# missing_packages NAME...: the names dpkg does not list as installed.
missing_packages() {
  local p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}

# The optional test packages: installed when apt can, one at a time so that one that cannot be
# installed (no such package on this release, no network, no root) leaves the others; never fatal.
install_test_packages() {
  local missing=() p sudo=()
  mapfile -t missing < <(missing_packages "${TEST_PACKAGES[@]}")
  ((${#missing[@]} == 0)) && return 0
  if [[ $(id -u) -ne 0 ]]; then
    if ! command -v sudo >/dev/null || ! sudo -n true 2>/dev/null; then
      echo "run.sh: not installing ${missing[*]} (no root and no sudo): their tests will say they are skipped" >&2
      return 0
    fi
    sudo=(sudo -n)
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq || true
  for p in "${missing[@]}"; do
    echo "run.sh: installing the test package $p" >&2
    "${sudo[@]}" apt-get install -y -qq --no-install-recommends "$p" ||
      echo "run.sh: could not install $p: the tests that need it will say they are skipped" >&2
  done
}

install_packages() {
  local missing=()
  for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  ((${#missing[@]} == 0)) && return 0
  echo "run.sh: installing ${missing[*]}" >&2
  local sudo=()
  if [[ $(id -u) -ne 0 ]]; then
    command -v sudo >/dev/null || { echo "run.sh: need root or sudo to install: ${missing[*]}" >&2; exit 2; }
    sudo=(sudo)
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

# build DIR [cmake -D options...] [-- targets...]
build() {
  local dir=${1:-${BUILD_DIR:-build}}
  shift || true
  local opts=() targets=()
  while (($#)); do
    if [[ $1 == -- ]]; then shift; targets=("$@"); break; fi
    opts+=("$1"); shift
  done
  local werror=OFF
  [[ ${LIPBENCH_WERROR:-0} == 1 ]] && werror=ON
  cmake -S "$ROOT" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DLIPBENCH_WERROR=$werror "${opts[@]}" >/dev/null
  if ((${#targets[@]})); then
    cmake --build "$dir" -j"$(nproc)" --target "${targets[@]}"
  else
    cmake --build "$dir" -j"$(nproc)"
  fi
}

# The sanitized pass: every reader of outside files (io), the metrics, the runner and the CLI
# (whose tests run the sanitized lipbench binary). The baselines, reports and long end-to-end
# targets run in the normal pass only (the mini-set baselines take most of the time under ASan).
# The tree is configured without the renderer (-DLIPBENCH_RENDER=OFF): VTK is not built, and the
# test cases that draw ([render]) are not registered there (tests/CMakeLists.txt).
SANITIZE_TARGETS=(lipbench test_core test_io_npy test_io_pickle test_io_audio_mesh test_io_store test_io_data test_io_errors
  test_io_fuzz test_metrics test_pipeline test_cli test_runner test_codetalker test_adapt test_preprocess test_reliability)
SANITIZE_OPTIONS=(-DLIPBENCH_SANITIZE=ON -DCMAKE_CXX_FLAGS_RELEASE=-O1 -DLIPBENCH_WERROR=OFF -DLIPBENCH_RENDER=OFF)

sanitize_tests() {
  # detect_leaks=0: OpenMesh 9.0's PLY reader leaks 16 bytes per file with extra properties.
  export ASAN_OPTIONS=detect_leaks=0:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1
  local targets=() labels=()
  if [[ ${LIPBENCH_SANITIZE:-} == all ]]; then
    build build-asan "${SANITIZE_OPTIONS[@]}"
    (cd build-asan && ctest --output-on-failure -j"$(nproc)" --timeout 900)
    return
  fi
  for t in "${SANITIZE_TARGETS[@]}"; do
    if [[ $t == lipbench ]]; then
      targets+=("$t")
    elif grep -q "lipbench_test($t " "$ROOT/tests/CMakeLists.txt"; then
      targets+=("$t")
      labels+=("$t")
    fi
  done
  build build-asan "${SANITIZE_OPTIONS[@]}" -- "${targets[@]}"
  local re
  re="^($(IFS='|'; echo "${labels[*]}"))\$"
  # -LE sweep: the N-shard oracles (every N of run, leaderboard and merge against the unsharded job,
  # tagged [sweep]) run in the normal pass; the sanitized pass keeps the shard code's refusal and
  # single-merge tests. -LE unsanitized: long computations whose code other sanitized tests cover
  # (the FLAME layer's sequences and whole-model parities, the BIWI mini set's baselines end to end,
  # CodeTalker's every-fixture parity: its .pth run stays; the 2 GB RSS walk, whose RSS ASan
  # changes; export_imitator.py's two runs, which are Python and torch).
  # (The RSS walk is a hidden Catch test, [.slow], whose tags are not labels: excluded by name.)
  (cd build-asan && ctest --output-on-failure -j"$(nproc)" --timeout 900 -L "$re" -LE '^(sweep|unsanitized)$' \
    -E '^map_npy walks a 2 GB')
}

cmd=${1:-}
case "$cmd" in
  build)
    install_packages
    build
    ;;
  test)
    install_packages
    install_test_packages
    build
    (cd "${BUILD_DIR:-build}" && ctest --output-on-failure -j"$(nproc)" --timeout 600)
    ;;
  sanitize)
    install_packages
    echo "run.sh: the sanitized pass (ASan + UBSan, build-asan)" >&2
    sanitize_tests
    ;;
  demo)
    install_packages
    build "${BUILD_DIR:-build}" -- lipbench  # and the rendering plugin it draws with; not the tests
    bash "$ROOT/tools/demo.sh" "$ROOT/${BUILD_DIR:-build}/bin/lipbench" "$ROOT/out/demo"
    ;;
  *)
    echo "usage: ./run.sh demo|test|sanitize|build" >&2
    exit 2
    ;;
esac
