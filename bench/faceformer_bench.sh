#!/usr/bin/env bash
# FaceFormer: lipbench (build/bin/faceformer_predict: load the .pth, predict, write the .npy — the
# whole process) against the official predict() (PyTorch, the official faceformer.py + wav2vec.py
# with tools/fixtures/hf_stub; forward alone), full-size random weights made here (never committed),
# 4 s and 20 s of audio, the same threads.
#   LIPBENCH_FACEFORMER_REPO=<git dir of EvelynFan/FaceFormer> bench/faceformer_bench.sh [THREADS] [DATASETS]
# DATASETS: "vocaset biwi" (default). LIPBENCH_BENCH_REPS (default 3): runs per side and length,
# alternating; the table gives medians and the range. LIPBENCH_BENCH_SECONDS (default "4 20"): the lengths.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
bin=${LIPBENCH_FACEFORMER_BIN:-$root/build/bin/faceformer_predict}
repo=${LIPBENCH_FACEFORMER_REPO:?set LIPBENCH_FACEFORMER_REPO to a git dir of EvelynFan/FaceFormer}
py=/usr/bin/python3
threads=${1:-2}
datasets=${2:-vocaset biwi}
work=${LIPBENCH_BENCH_DIR:-/tmp/lipbench-faceformer-bench}
reps=${LIPBENCH_BENCH_REPS:-3}
mkdir -p "$work"
export OPENBLAS_NUM_THREADS=$threads OMP_NUM_THREADS=$threads
$py "$here/bench_audio.py" "$work" --template template_15069.npy=15069 --template template_70110.npy=70110
echo "each side run $reps times, alternating; medians (min–max); speed-up = PyTorch forward / lipbench whole process;"
echo "CPU = user + system seconds (lipbench: the whole process; PyTorch: predict() alone, process_time)"
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| set-up | audio | frames | lipbench wall (whole process) | lipbench CPU | peak RSS | official predict() wall | its CPU | PyTorch peak RSS | speed-up wall | speed-up CPU | max abs diff |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
for ds in $datasets; do
  v=15069; [[ $ds == biwi ]] && v=70110
  [[ -f $work/$ds.pth ]] || $py "$here/faceformer_official.py" make --repo "$repo" --dataset "$ds" --out "$work/$ds.pth"
  for sec in ${LIPBENCH_BENCH_SECONDS:-4 20}; do
    : >"$work/lb.times"
    : >"$work/pt.times"
    for ((r = 0; r < reps; ++r)); do
      /usr/bin/time -f "%e %M %U %S" -o "$work/lb.time" "$bin" "$work/$ds.pth" "$work/a$sec.wav" "$work/template_$v.npy" 1 \
        "$work/lb_${ds}_$sec.npy" "$threads"
      cat "$work/lb.time" >>"$work/lb.times"
      /usr/bin/time -f "%e %M" -o "$work/pt.time" $py "$here/faceformer_official.py" run --repo "$repo" --dataset "$ds" \
        --model "$work/$ds.pth" --audio "$work/a$sec.wav" --template "$work/template_$v.npy" --condition 1 \
        --threads "$threads" --out "$work/pt_${ds}_$sec.npy" >"$work/pt.out"
      read -r _ pt_kb <"$work/pt.time"
      echo "$(sed -n 's/forward: \([0-9.]*\) s, cpu \([0-9.]*\) s/\1 \2/p' "$work/pt.out") $pt_kb" >>"$work/pt.times"
    done
    $py - "$work" "$ds" "$sec" <<'PY'
import sys, numpy as np
w, ds, sec = sys.argv[1:]
lb = np.loadtxt("%s/lb.times" % w, ndmin=2); pt = np.loadtxt("%s/pt.times" % w, ndmin=2)
a = np.load("%s/lb_%s_%s.npy" % (w, ds, sec)); b = np.load("%s/pt_%s_%s.npy" % (w, ds, sec))
lbm, ptm = np.median(lb[:, 0]), np.median(pt[:, 0])
lbc, ptc = np.median(lb[:, 2] + lb[:, 3]), np.median(pt[:, 1])
print("| %s | %s s | %d | %.2f s (%.2f–%.2f) | %.2f s | %d MB | %.2f s (%.2f–%.2f) | %.2f s | %d MB | **%.1f×** | **%.1f×** | %.1e m |" % (
    ds, sec, a.shape[0], lbm, lb[:, 0].min(), lb[:, 0].max(), lbc, int(lb[:, 1].max()) // 1024, ptm, pt[:, 0].min(),
    pt[:, 0].max(), ptc, int(pt[:, 2].max()) // 1024, ptm / lbm, ptc / lbc, np.abs(a.astype(np.float64) - b).max()))
PY
  done
done
