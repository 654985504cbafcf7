#!/usr/bin/env bash
# The size of report.html's viewer data at VOCASET's scale (docs/REPORTS.md, "Viewer"; issue #27):
# `synth --preset full` (V = 5023, 60 fps ground truth, ~5 GB), two methods (ridge, retrieval) fitted
# and predicted on the test split at 30 fps, and `report --viewer` of the test sentence whose aligned
# length is closest to 4 s (120 frames). Prints the report's viewer note and the sizes.
#   bench/viewer_size.sh LIPBENCH_BINARY [WORK_DIR]     (WORK_DIR default /tmp/lipbench-viewer-size, kept)
set -euo pipefail
bin=$(realpath "$1")
work=${2:-/tmp/lipbench-viewer-size}
mkdir -p "$work"
cd "$work"
[[ -e full/synth.json ]] || "$bin" synth --preset full --out full --force -q
[[ -e lb/retrieval.json ]] || "$bin" leaderboard --data full --split test --methods ridge,retrieval --out lb --quiet
seq=$(/usr/bin/python3 -c "
import json; s = json.load(open('lb/ridge.json'))['sequences']
print(min(s, key=lambda q: abs(q['frames'] - 120))['id'])")
frames=$(/usr/bin/python3 -c "
import json,sys; print([q['frames'] for q in json.load(open('lb/ridge.json'))['sequences'] if q['id'] == sys.argv[1]][0])" "$seq")
echo "sequence $seq: $frames aligned frames at 30 fps, V = 5023, ground truth + ridge + retrieval"
rm -rf rep
/usr/bin/time -f "report: %e s wall, %U s user, %S s sys" \
  "$bin" report --results lb/ridge.json lb/retrieval.json --data full --plots 0 --viewer "$seq" --out rep
echo "report.html: $(stat -c %s rep/report.html) bytes; without the viewer:"
"$bin" report --results lb/ridge.json lb/retrieval.json --data full --plots 0 --no-viewer --out rep_none --quiet
echo "report.html: $(stat -c %s rep_none/report.html) bytes"
uptime
