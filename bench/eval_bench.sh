#!/usr/bin/env bash
# lipbench eval vs the numpy pipeline users run today, on a VOCASET-test-sized set
# (39 sequences of ~4 s, V = 5023, ground truth 60 fps, predictions 30 fps).
#   bench/eval_bench.sh [WORK_DIR] [THREADS]
# Prints: time to read the inputs from the page cache (cat), lipbench eval time and peak RSS,
# numpy pipeline time and peak RSS, the ratios, and whether the metric values agree.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
work=${1:-/tmp/lipbench-bench-eval}
threads=${2:-2}
bin=${LIPBENCH_BIN:-$root/build/bin/lipbench}  # LIPBENCH_BIN: another build
py=/usr/bin/python3
[[ -x $bin ]] || { echo "build first: ./run.sh build" >&2; exit 2; }
[[ -d $work/data ]] || $py "$here/make_eval_data.py" "$work"

files=$(ls "$work"/data/vertices_npy/*.npy "$work"/pred/*.npy)
bytes=$(du -cb $files | tail -1 | cut -f1)
cat $files > /dev/null  # warm the page cache
t_read=$( { /usr/bin/time -f "%e" cat $files > /dev/null; } 2>&1 )
t_read2=$( { /usr/bin/time -f "%e" cat $files > /dev/null; } 2>&1 )
t_read=$(echo "$t_read $t_read2" | awk '{print ($1<$2)?$1:$2}')

out=$( { /usr/bin/time -f "%e %M" "$bin" eval --data "$work/data" --pred "$work/pred" --metrics all \
        --threads "$threads" --quiet --json "$work/lipbench.json" > /dev/null; } 2>&1 )
t_lb=$(echo "$out" | tail -1 | cut -d' ' -f1); rss_lb=$(echo "$out" | tail -1 | cut -d' ' -f2)
out1=$( { /usr/bin/time -f "%e %M" "$bin" eval --data "$work/data" --pred "$work/pred" --metrics all \
        --threads 1 --quiet --json "$work/lipbench1.json" > /dev/null; } 2>&1 )
t_lb1=$(echo "$out1" | tail -1 | cut -d' ' -f1)
out=$( { /usr/bin/time -f "%e %M" $py "$here/peer_eval.py" "$work/data" "$work/pred" "$work/numpy.json"; } 2>&1 )
t_np=$(echo "$out" | tail -1 | cut -d' ' -f1); rss_np=$(echo "$out" | tail -1 | cut -d' ' -f2)

echo "inputs: $(ls "$work"/pred/*.npy | wc -l) sequences, $((bytes / 1000000)) MB (gt 60 fps + pred 30 fps)"
echo "read inputs from page cache (cat):  ${t_read} s"
echo "lipbench eval --threads $threads:         ${t_lb} s, peak RSS $((rss_lb / 1024)) MB"
echo "lipbench eval --threads 1:         ${t_lb1} s"
echo "numpy pipeline (peer_eval.py):     ${t_np} s, peak RSS $((rss_np / 1024)) MB"
$py - "$work" "$t_read" "$t_lb" "$t_np" <<'PY'
import json, sys
work, t_read, t_lb, t_np = sys.argv[1], *map(float, sys.argv[2:])
lb = json.load(open(work + "/lipbench.json"))["metrics"]
lb1 = json.load(open(work + "/lipbench1.json"))["metrics"]
npj = json.load(open(work + "/numpy.json"))
worst = max(abs(lb[k]["value"] - v) / max(abs(v), 1e-30) for k, v in npj.items())
print("speed-up vs numpy: %.1fx   eval / read time: %.2fx" % (t_np / t_lb, t_lb / max(t_read, 1e-3)))
print("max relative difference lipbench vs numpy over %d metrics: %.2e" % (len(npj), worst))
print("threads 1 vs N identical:", all(lb[k]["value"] == lb1[k]["value"] for k in lb))
PY
