#!/usr/bin/env bash
# lipbench's two commands (README):
#   ./run.sh demo   install what is missing, build, run the main job on the embedded dataset
#   ./run.sh test   install what is missing, build, run every test (ctest)
#   ./run.sh build  install what is missing and build only
# Environment: LIPBENCH_WERROR=1 builds with -Werror (CI); BUILD_DIR (default build);
#              LIPBENCH_SANITIZE=1 builds an ASan+UBSan tree in build-asan and tests it.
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
)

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

build() {
  local dir=${1:-${BUILD_DIR:-build}}
  shift || true
  local werror=OFF
  [[ ${LIPBENCH_WERROR:-0} == 1 ]] && werror=ON
  cmake -S "$ROOT" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DLIPBENCH_WERROR=$werror "$@" >/dev/null
  cmake --build "$dir" -j"$(nproc)"
}

cmd=${1:-}
case "$cmd" in
  build)
    install_packages
    build
    ;;
  test)
    install_packages
    build
    (cd "${BUILD_DIR:-build}" && ctest --output-on-failure -j"$(nproc)" --timeout 600)
    if [[ ${LIPBENCH_SANITIZE:-0} == 1 ]]; then
      # detect_leaks=0: OpenMesh 9.0's PLY reader leaks 16 bytes per file with extra properties.
      export ASAN_OPTIONS=detect_leaks=0
      build build-asan -DLIPBENCH_SANITIZE=ON
      (cd build-asan && ctest --output-on-failure -j"$(nproc)" --timeout 900)
    fi
    ;;
  demo)
    install_packages
    build
    bash "$ROOT/tools/demo.sh" "$ROOT/${BUILD_DIR:-build}/bin/lipbench" "$ROOT/out/demo"
    ;;
  *)
    echo "usage: ./run.sh demo|test|build" >&2
    exit 2
    ;;
esac
