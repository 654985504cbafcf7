#!/usr/bin/env bash
# Fuzzes lipbench's parsers with libFuzzer + ASan + UBSan (fuzz/, docs/RELIABILITY.md):
#   bench/fuzz.sh SECONDS [target...]     e.g. bench/fuzz.sh 600   or   bench/fuzz.sh 60 fuzz_npy
# Installs clang-14 and libclang-rt-14-dev if missing, configures and builds build-fuzz with
# clang-14 (-DLIPBENCH_FUZZ=ON), writes the seed corpora from the fixtures (fuzz/make_seeds.py),
# then runs the targets ONE AT A TIME (one fuzzer process, no -jobs/-workers) for SECONDS each.
# Per target it prints executions, corpus size and findings (crash-/leak-/timeout-/oom- files in
# build-fuzz/artifacts/<target>/); exits 1 if any target has a finding. Everything it writes is
# under build-fuzz/: corpus/<target> (grows across runs), seeds/<target>, artifacts/<target>,
# logs/<target>.log, logs/<target>.errors.txt (lipbench errors the corpus reaches, counted). Environment: BUILD_DIR (default build-fuzz), MALLOC_LIMIT_MB (default 256).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
ALL=(fuzz_npy fuzz_npz fuzz_pickle fuzz_safetensors fuzz_torch fuzz_regions fuzz_h5attrs fuzz_predictions)

if [[ $# -lt 1 || ! $1 =~ ^[0-9]+$ ]]; then
  echo "usage: bench/fuzz.sh SECONDS [target...]   (targets: ${ALL[*]})" >&2
  exit 2
fi
SECONDS_PER_TARGET=$1
shift
TARGETS=("$@")
((${#TARGETS[@]} > 0)) || TARGETS=("${ALL[@]}")
for t in "${TARGETS[@]}"; do
  [[ " ${ALL[*]} " == *" $t "* ]] || { echo "fuzz.sh: unknown target '$t' (have: ${ALL[*]})" >&2; exit 2; }
done
B=${BUILD_DIR:-$ROOT/build-fuzz}
MALLOC_LIMIT_MB=${MALLOC_LIMIT_MB:-256}

# ---- clang-14 and its runtime (libFuzzer, sanitizers) from Debian
missing=()
for p in clang-14 libclang-rt-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} > 0)); then
  echo "fuzz.sh: installing ${missing[*]}" >&2
  sudo=()
  if [[ $(id -u) -ne 0 ]]; then
    command -v sudo >/dev/null || { echo "fuzz.sh: need root or sudo to install: ${missing[*]}" >&2; exit 2; }
    sudo=(sudo)
  fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# ---- build (only the fuzz targets and what they link)
if [[ ! -f $B/CMakeCache.txt ]]; then
  CC=clang-14 CXX=clang++-14 cmake -S "$ROOT" -B "$B" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DLIPBENCH_FUZZ=ON -DLIPBENCH_TESTS=OFF -DCMAKE_CXX_FLAGS=-Wno-unknown-warning-option >"$B.configure.log" 2>&1 ||
    { cat "$B.configure.log" >&2; exit 2; }
fi
cmake --build "$B" -j2 --target "${TARGETS[@]}" >"$B/build.log" 2>&1 || { tail -50 "$B/build.log" >&2; exit 2; }

# ---- seed corpora from the fixtures written by the real producers
if [[ ! -f $B/fixtures/.done ]]; then
  mkdir -p "$B/fixtures"
  /usr/bin/python3 "$ROOT/tools/make_fixtures.py" --out "$B/fixtures" >"$B/fixtures.log" 2>&1 ||
    { tail -20 "$B/fixtures.log" >&2; exit 2; }
  touch "$B/fixtures/.done"
fi
rm -rf "$B/seeds"
/usr/bin/python3 "$ROOT/fuzz/make_seeds.py" --fixtures "$B/fixtures" --out "$B/seeds"

# ---- run, one target at a time
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
mkdir -p "$B/logs"
status=0
summary=()
for t in "${TARGETS[@]}"; do
  corpus=$B/corpus/$t
  art=$B/artifacts/$t
  mkdir -p "$corpus" "$art"
  # Findings of earlier runs are kept, out of the way of this run's count.
  shopt -s nullglob
  old=("$art"/crash-* "$art"/leak-* "$art"/timeout-* "$art"/oom-* "$art"/slow-unit-*)
  if ((${#old[@]} > 0)); then
    keep="$art/previous-$(date +%Y%m%d-%H%M%S)"
    mkdir -p "$keep"
    mv "${old[@]}" "$keep/"
  fi
  shopt -u nullglob
  max_len=65536
  [[ $t == fuzz_predictions || $t == fuzz_h5attrs ]] && max_len=4096
  echo "== $t: ${SECONDS_PER_TARGET} s (log $B/logs/$t.log)"
  start=$(date +%s)
  set +e
  "$B/bin/$t" -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=2048 -malloc_limit_mb="$MALLOC_LIMIT_MB" \
    -timeout=10 -max_len="$max_len" -print_final_stats=1 -artifact_prefix="$art/" \
    "$corpus" "$B/seeds/$t" >"$B/logs/$t.log" 2>&1
  rc=$?
  set -e
  elapsed=$(($(date +%s) - start))
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$B/logs/$t.log" | tail -1 | awk '{print $2}')
  corp=$(grep -oE '(DONE|pulse|NEW|REDUCE|INITED).* corp: [0-9]+/[0-9]+[a-zA-Z]*' "$B/logs/$t.log" | tail -1 |
         grep -oE 'corp: [0-9]+/[0-9]+[a-zA-Z]*' | cut -d' ' -f2)
  shopt -s nullglob
  found=("$art"/crash-* "$art"/leak-* "$art"/timeout-* "$art"/oom-*)
  shopt -u nullglob
  line=$(printf '%-18s %5d s  execs %-10s corpus %-14s findings %d  (exit %d)' "$t" "$elapsed" "${execs:-?}" \
         "${corp:-?}" "${#found[@]}" "$rc")
  echo "$line"
  for f in "${found[@]}"; do
    echo "   finding: $f"
    grep -m1 -E 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error|unexpected exception|==ERROR' \
      "$B/logs/$t.log" | sed 's/^/     /' || true
  done
  # Which checks the corpus reaches (docs/RELIABILITY.md's bad-input table).
  "$ROOT/fuzz/tally_errors.sh" "$t" "$B" >"$B/logs/$t.errors.txt" 2>/dev/null || true
  summary+=("$line")
  if ((${#found[@]} > 0 || rc != 0)); then status=1; fi
done
echo
echo "== summary (corpus = files/bytes of the in-memory corpus at the end)"
printf '%s\n' "${summary[@]}"
exit $status
