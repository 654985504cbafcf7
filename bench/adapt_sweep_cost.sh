#!/usr/bin/env bash
# What one Table 1 sweep's adaptations cost (docs/SCALE.md "Cost on paper"): the full-size motion
# decoder (V = 5023) adapted with 1, 4, 10 and 20 references of 120 frames (the sweep's rows), the
# official protocol's 300 + 300 epochs with validation, features given (bench/make_adapt_bench.py).
#   bench/adapt_sweep_cost.sh [WORK_DIR] [THREADS] [EPOCHS]   (defaults /tmp/lipbench-sweep-cost 2 300,300)
# Prints per row: wall seconds, user+sys CPU seconds, the load average before it.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
work=${1:-/tmp/lipbench-sweep-cost}
threads=${2:-2}
epochs=${3:-300,300}
bin=${LIPBENCH_BIN:-$root/build/bin/lipbench}
[[ -x $bin ]] || { echo "build first: ./run.sh build (or set LIPBENCH_BIN)" >&2; exit 2; }
printf '%-5s %9s %9s  %s\n' refs wall_s cpu_s load
for n in 1 4 10 20; do
  [[ -f $work/$n/features.npz ]] || /usr/bin/python3 "$here/make_adapt_bench.py" "$work/$n" "$n" >/dev/null
  rm -f "$work/$n/adapted.safetensors" "$work/$n/adapted.safetensors.log.json"
  load=$(cut -d' ' -f1-3 /proc/loadavg)
  /usr/bin/time -f '%e %U %S' -o "$work/$n/time.txt" env LIPBENCH_NO_PROGRESS=1 "$bin" adapt \
    --model "$work/$n/decoder.safetensors" --features-npz "$work/$n/features.npz" --protocol official \
    --epochs "$epochs" --threads "$threads" --quiet --out "$work/$n/adapted.safetensors"
  read -r wall user sys <"$work/$n/time.txt"
  printf '%-5s %9.1f %9.1f  %s\n' "$n" "$wall" "$(echo "$user + $sys" | bc)" "$load"
done
