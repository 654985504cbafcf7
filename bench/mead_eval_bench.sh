#!/usr/bin/env bash
# lipbench eval on 3D MEAD's FLAME parameters (synth --preset mead-mini, 21 sequences, 285 frames,
# V = 5023) vs the same ground truth as vertex files (a FaceFormer-layout copy written by numpy's
# conversion, tools/mead_to_vertices.py): the cost of converting parameters while scoring, and the
# FLAME model's load. Prints the best of 3 of each, wall and CPU (user + sys), and the load average.
#   bench/mead_eval_bench.sh [WORK_DIR] [THREADS]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
work=${1:-/tmp/lipbench-bench-mead}
threads=${2:-2}
bin=${LIPBENCH_BIN:-$root/build/bin/lipbench}
py=/usr/bin/python3
[[ -x $bin ]] || { echo "build first: ./run.sh build" >&2; exit 2; }
if [[ ! -d $work/ff ]]; then
  "$bin" synth --preset mead-mini --out "$work/mead" --force -q
  $py "$root/tools/mead_to_vertices.py" --data "$work/mead" --flame-model "$work/mead/generic_model.npz" --out "$work/pred"
  mkdir -p "$work/ff/vertices_npy"
  $py -c "
import numpy as np, os, sys
src, dst = sys.argv[1:3]
for f in os.listdir(src):
    v = np.load(os.path.join(src, f)); np.save(os.path.join(dst, f), v.reshape(v.shape[0], -1))
" "$work/pred" "$work/ff/vertices_npy"
  cp "$work/mead/regions.json" "$work/ff/"
fi
model=$work/mead/generic_model.npz
best() { sort -n | head -1; }
measure() {  # label, eval arguments... → best wall and its CPU
  local label=$1; shift
  local rows=""
  for k in 1 2 3; do
    rows+="$( { /usr/bin/time -f "%e %U %S" "$bin" eval "$@" --metrics lve_meshtalk,mve --threads "$threads" --quiet; } 2>&1 | tail -1)"$'\n'
  done
  echo "$rows" | grep . | sort -n | head -1 | awk -v l="$label" '{printf "%-44s %6.2f s wall  %6.2f s cpu\n", l, $1, $2 + $3}'
}
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg), threads $threads"
measure "vertex ground truth (FaceFormer layout)" --data "$work/ff" --pred "$work/pred" --data-fps 25 --pred-fps 25
measure "FLAME parameters, 1 sequence (model load)" --data "$work/mead" --pred "$work/pred" --flame-model "$model" --split rest
measure "FLAME parameters, 21 sequences" --data "$work/mead" --pred "$work/pred" --flame-model "$model"
