#!/usr/bin/env bash
# `lipbench run` vs the PyTorch reference's forward pass (tools/reference_imitator.py), full-size
# Imitator configuration with random weights (V = 5023), 4 s and 20 s of audio, same threads.
#   bench/runner_bench.sh [THREADS]        (build first: ./run.sh build)
# Prints wall times, the ratio, FLOPs, GFLOP/s, the sgemm ceiling (numpy → the same OpenBLAS),
# peak RSS, and the max |Δ| between the two outputs. LIPBENCH_BENCH_REPS (default 5): runs per
# side and length, alternating lipbench and PyTorch; the table gives medians and the range.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
bin=${LIPBENCH_BIN:-$root/build/bin/lipbench}
py=/usr/bin/python3
threads=${1:-2}
work=${LIPBENCH_BENCH_DIR:-/tmp/lipbench-runner-bench}
mkdir -p "$work"
export LIPBENCH_NO_PROGRESS=1

[[ -f $work/full.safetensors ]] || $py "$root/tools/reference_imitator.py" random --preset full --seed 0 --out "$work/full.safetensors" >/dev/null
$py "$here/bench_audio.py" "$work" --template template.npy=5023,3
cfg=$($py -c "import json,sys; sys.path.insert(0,'$root/tools'); import reference_imitator as r; print(json.dumps(r.preset('full')))")
ceiling=$(OPENBLAS_NUM_THREADS=$threads $py -c "
import numpy as np, time
a = np.random.rand(2048, 2048).astype(np.float32); b = np.random.rand(2048, 2048).astype(np.float32)
a @ b; best = 1e9
for _ in range(5):
    t = time.perf_counter(); a @ b; best = min(best, time.perf_counter() - t)
print('%.1f' % (2 * 2048**3 / best / 1e9))")
echo "machine sgemm ceiling (numpy/OpenBLAS, 2048³, $threads threads): $ceiling GFLOP/s"
reps=${LIPBENCH_BENCH_REPS:-5}
echo "each side run $reps times, alternating; times are medians (min–max in brackets); speed-up = median / median"
echo "| audio | T30 | lipbench run (wall, incl. load) | peak RSS | PyTorch forward (excl. load) | PyTorch peak RSS | speed-up | FLOPs (cached) | lipbench GFLOP/s | max abs diff |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for sec in 4 20; do
  : >"$work/lb.times"
  : >"$work/pt.times"
  for ((r = 0; r < reps; ++r)); do
    /usr/bin/time -f "%e %M" -o "$work/lb.time" "$bin" run --model "$work/full.safetensors" --audio "$work/a$sec.wav" \
      --template "$work/template.npy" --condition 2 --threads "$threads" --quiet --out "$work/lb$sec.npy"
    cat "$work/lb.time" >>"$work/lb.times"
    /usr/bin/time -f "%e %M" -o "$work/pt.time" $py "$root/tools/reference_imitator.py" run --model "$work/full.safetensors" \
      --audio "$work/a$sec.wav" --template "$work/template.npy" --condition 2 --threads "$threads" --time --out "$work/pt$sec.npy" >"$work/pt.out"
    read -r _ pt_kb <"$work/pt.time"
    echo "$(sed -n 's/forward: \([0-9.]*\) s.*/\1/p' "$work/pt.out") $pt_kb" >>"$work/pt.times"
  done
  fl=$($py "$here/runner_flops.py" "$cfg" $((16000 * sec)))
  $py - "$work" "$sec" "$fl" <<'PY'
import sys, json, numpy as np
w, sec, fl = sys.argv[1:]
f = json.loads(fl)
lb = np.loadtxt("%s/lb.times" % w, ndmin=2); pt = np.loadtxt("%s/pt.times" % w, ndmin=2)
lbm, ptm = np.median(lb[:, 0]), np.median(pt[:, 0])
d = np.abs(np.load("%s/lb%s.npy" % (w, sec)).astype(np.float64) - np.load("%s/pt%s.npy" % (w, sec))).max()
print("| %s s | %d | %.2f s (%.2f–%.2f) | %d MB | %.2f s (%.2f–%.2f) | %d MB | **%.2f×** | %.1f G | %.1f | %.1e m |" % (
    sec, f["t30"], lbm, lb[:, 0].min(), lb[:, 0].max(), int(lb[:, 1].max()) // 1024, ptm, pt[:, 0].min(), pt[:, 0].max(),
    int(pt[:, 1].max()) // 1024, ptm / lbm, f["total_cached"] / 1e9, f["total_cached"] / 1e9 / lbm, d))
print("  (%s s: per-run ratios %s; decoder FLOPs: cached %.2f M, naive loop %.2f M; CNN %.1f G, encoder layers %.1f G, pos conv %.1f G)" % (
    sec, " ".join("%.2f" % (p / l) for p, l in zip(pt[:, 0], lb[:, 0])),
    f["decoder_cached"] / 1e6, f["decoder_naive"] / 1e6, f["cnn"] / 1e9, f["encoder_layers"] / 1e9, f["pos_conv"] / 1e9),
    file=sys.stderr)
PY
done
