#!/usr/bin/env bash
# CodeTalker: `lipbench run` (the whole process: start-up, reading and checking both checkpoints,
# the forward pass, writing P.npy and its record) against the official predict() (PyTorch 1.13,
# the official models/ with tools/fixtures/hf_stub; predict() alone, after import, construction and
# loading), full-size random weights made here with the official classes (never committed), the
# same threads, 4 s and 20 s of audio; peak RSS of both sides; max |lipbench − official|.
#   LIPBENCH_CODETALKER_REPO=<git dir of Doubiiu/CodeTalker> bench/codetalker_bench.sh [THREADS] [DATASETS]
# DATASETS: "biwi vocaset" (default). LIPBENCH_BENCH_REPS (default 3): runs per side and length,
# alternating; the table gives medians and the range. LIPBENCH_BENCH_SECONDS (default "4 20").
# The official loop re-decodes the whole prefix at every frame (O(T²) rows through the 1024 → V
# output layer), so its 20 s run takes minutes; LIPBENCH_BENCH_OFFICIAL_MAX_SECONDS (default 20)
# skips the official side beyond that length. The model's SHA-256 (run.json) is cached by a first
# run (the bench's own cache under the work folder), as a user's second run of a model sees it.
# Exit 1 when a set-up misses the goal at 4 s: lipbench's whole process ≥ 3× faster than predict().
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
bin=${LIPBENCH_BIN:-$root/build/bin/lipbench}
repo=${LIPBENCH_CODETALKER_REPO:?set LIPBENCH_CODETALKER_REPO to a git dir of Doubiiu/CodeTalker}
py=/usr/bin/python3
threads=${1:-2}
datasets=${2:-biwi vocaset}
work=${LIPBENCH_BENCH_DIR:-/tmp/lipbench-codetalker-bench}
reps=${LIPBENCH_BENCH_REPS:-3}
official_max=${LIPBENCH_BENCH_OFFICIAL_MAX_SECONDS:-20}
mkdir -p "$work"
export OPENBLAS_NUM_THREADS=$threads OMP_NUM_THREADS=$threads LIPBENCH_NO_PROGRESS=1 XDG_CACHE_HOME=$work/cache
$py "$here/bench_audio.py" "$work" --template template_15069.npy=15069 --template template_70110.npy=70110
echo "lipbench: $bin ($("$bin" --version 2>/dev/null | head -1)); $threads threads; each side run $reps times, alternating; medians (min–max)"
echo "speed-up = official predict() / lipbench whole process; CPU = user + system seconds (lipbench: the whole process; PyTorch: predict() alone, process_time)"
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| set-up | audio | frames | lipbench wall (whole process) | lipbench CPU | peak RSS | official predict() wall | its CPU | PyTorch peak RSS | speed-up wall | speed-up CPU | max abs diff |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
status=0
for ds in $datasets; do
  v=15069; [[ $ds == biwi ]] && v=70110
  [[ -f $work/${ds}_stage2.pth.tar ]] || $py "$here/codetalker_official.py" make --repo "$repo" --dataset "$ds" --out "$work"
  lb() {  # lb SEC OUT_TIMES: one whole `lipbench run`; appends "wall peak_kB user sys"
    /usr/bin/time -f "%e %M %U %S" -o "$work/lb.time" "$bin" run --model "$work/${ds}_stage2.pth.tar" \
      --vqvae "$work/${ds}_stage1.pth.tar" --audio "$work/a$1.wav" --template "$work/template_$v.npy" --condition 0 \
      --threads "$threads" --quiet --out "$work/lb_${ds}_$1.npy"
    cat "$work/lb.time" >>"$2"
  }
  lb 4 "$work/prime.times"  # puts both checkpoints' hashes in the bench's cache
  for sec in ${LIPBENCH_BENCH_SECONDS:-4 20}; do
    : >"$work/lb.times"
    : >"$work/pt.times"
    for ((r = 0; r < reps; ++r)); do
      lb "$sec" "$work/lb.times"
      if ((sec <= official_max)); then
        /usr/bin/time -f "%e %M" -o "$work/pt.time" $py "$here/codetalker_official.py" run --repo "$repo" --dataset "$ds" \
          --dir "$work" --audio "$work/a$sec.wav" --template "$work/template_$v.npy" --condition 0 \
          --threads "$threads" --out "$work/pt_${ds}_$sec.npy" >"$work/pt.out"
        read -r _ pt_kb <"$work/pt.time"
        echo "$(sed -n 's/forward: \([0-9.]*\) s, cpu \([0-9.]*\) s/\1 \2/p' "$work/pt.out") $pt_kb" >>"$work/pt.times"
      fi
    done
    $py - "$work" "$ds" "$sec" <<'PY' || status=1
import os, sys, numpy as np
w, ds, sec = sys.argv[1:]
lb = np.loadtxt("%s/lb.times" % w, ndmin=2)
a = np.load("%s/lb_%s_%s.npy" % (w, ds, sec))
lbm, lbc = np.median(lb[:, 0]), np.median(lb[:, 2] + lb[:, 3])
row = "| %s | %s s | %d | %.2f s (%.2f–%.2f) | %.2f s | %d MB |" % (
    ds, sec, a.shape[0], lbm, lb[:, 0].min(), lb[:, 0].max(), lbc, int(lb[:, 1].max()) // 1024)
if os.path.getsize("%s/pt.times" % w) == 0:
    print(row + " not run | | | | | |")
    sys.exit(0)
pt = np.loadtxt("%s/pt.times" % w, ndmin=2)
b = np.load("%s/pt_%s_%s.npy" % (w, ds, sec))
ptm, ptc = np.median(pt[:, 0]), np.median(pt[:, 1])
print(row + " %.2f s (%.2f–%.2f) | %.2f s | %d MB | **%.1f×** | **%.1f×** | %.1e m |" % (
    ptm, pt[:, 0].min(), pt[:, 0].max(), ptc, int(pt[:, 2].max()) // 1024, ptm / lbm, ptc / lbc,
    np.abs(a.astype(np.float64) - b.reshape(a.shape)).max()))
if sec == "4" and ptm / lbm < 3:
    print("  %s at 4 s: %.2f× the official predict(), short of the 3× goal" % (ds, ptm / lbm), file=sys.stderr)
    sys.exit(1)
PY
  done
done
exit $status
