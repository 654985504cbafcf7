#!/usr/bin/env bash
# Builds and runs the Google Benchmark programs of bench/ (the runner's and the metrics' kernels)
# and prints a summary table against the ceilings of the same run (bench/bench_summary.py).
#   bench/run_benchmarks.sh [OUT_DIR] [benchmark flags...]
#   bench/run_benchmarks.sh bench/results --benchmark_repetitions=3   # medians of 3 (RESULTS.md)
#   bench/run_benchmarks.sh /tmp/b --benchmark_filter=gemm
# OUT_DIR (default bench/results, not committed) receives one JSON file per program. The build
# directory is LIPBENCH_BENCH_BUILD (default build-bench), configured Release with
# -DLIPBENCH_BENCH=ON and without the tests. The machine's OPENBLAS_CORETYPE is used as it is set;
# `env -u OPENBLAS_CORETYPE bench/run_benchmarks.sh` lets lipbench choose (bench/RESULTS.md).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-bench/results}
shift || true
build=${LIPBENCH_BENCH_BUILD:-build-bench}
programs=(lipbench_bench_runner lipbench_bench_metrics)

cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DLIPBENCH_BENCH=ON -DLIPBENCH_TESTS=OFF >/dev/null
cmake --build "$build" -j2 --target "${programs[@]}"
mkdir -p "$out"
echo "load average before: $(cat /proc/loadavg)"
for p in "${programs[@]}"; do
  "$build/bin/$p" --benchmark_out="$out/$p.json" --benchmark_out_format=json "$@"
done
echo "load average after: $(cat /proc/loadavg)"
files=()
for p in "${programs[@]}"; do files+=("$out/$p.json"); done
python3 bench/bench_summary.py "${files[@]}"
