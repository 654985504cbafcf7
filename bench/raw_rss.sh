#!/usr/bin/env bash
# Peak resident memory of lipbench on a ~2 GB raw-VOCASET data_verts.npy (memory-mapped, never
# read whole): `inspect` summarising every value, and `eval` scoring every sequence.
#   bench/raw_rss.sh [WORK_DIR] [GB]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=$here/../build/bin/lipbench
work=${1:-/tmp/lipbench-bench-raw}
gb=${2:-2}
[[ -f $work/raw/data_verts.npy ]] || /usr/bin/python3 "$here/make_raw_vocaset.py" "$work" --gb "$gb"
ls -l "$work/raw/data_verts.npy"
/usr/bin/time -f "inspect data_verts.npy: %e s, peak RSS %M KB" "$bin" inspect "$work/raw/data_verts.npy" > /dev/null
/usr/bin/time -f "eval (raw layout, all sequences, --metrics all): %e s, peak RSS %M KB" \
  "$bin" eval --data "$work/raw" --pred "$work/pred" --lip-pair 3533,3509 --quiet --json "$work/r.json" > /dev/null
echo "largest sequence pair: $(( 240 * 5023 * 12 / 1024 )) KB gt + $(( 120 * 5023 * 12 / 1024 )) KB pred"
