#!/usr/bin/env bash
# The whole process of `lipbench run` (start-up, reading and checking the model, hashing it for
# run.json, the forward pass, writing P.npy and its record) against the PyTorch reference's
# forward pass alone (tools/reference_imitator.py run --time), same threads, full-size Imitator
# with random weights (V = 5023), 4 s and 20 s of audio; peak RSS at 4 s, 20 s and 60 s.
#   bench/run_bench.sh [THREADS]        (build first: ./run.sh build)
# lipbench runs twice per round: with the model's hash in the cache (what a user's second and
# later runs of the same model see) and with LIPBENCH_HASH_CACHE=0 (the hash computed while the
# model runs, what a first run sees). "forward" is the sum of LIPBENCH_PROFILE's stages (one
# cached run): the gap between it and the whole process is what start-up, I/O and hashing cost,
# the part of `lipbench run` that the compute benchmark (bench/runner_bench.sh) does not show.
# LIPBENCH_BENCH_REPS (default 5) rounds, each running the three one after the other; medians
# with the range. The bench's hash cache is its own (XDG_CACHE_HOME under the work folder).
# Exit 1 when a goal is missed: lipbench (cached hash) ≥ 3× PyTorch at 4 s and under 0.4 s.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
bin=${LIPBENCH_BIN:-$root/build/bin/lipbench}
py=/usr/bin/python3
threads=${1:-2}
work=${LIPBENCH_BENCH_DIR:-/tmp/lipbench-run-bench}
reps=${LIPBENCH_BENCH_REPS:-5}
mkdir -p "$work"
export LIPBENCH_NO_PROGRESS=1
export XDG_CACHE_HOME=$work/cache
unset LIPBENCH_HASH_CACHE LIPBENCH_PROFILE

model=$work/full.safetensors
[[ -f $model ]] || $py "$root/tools/reference_imitator.py" random --preset full --seed 0 --out "$model" >/dev/null
# Older than the cache's 2 s margin (core/file_hash.hpp), so that a run may store its hash.
touch -d '1 minute ago' "$model"
$py "$here/bench_audio.py" "$work" --template template.npy=5023,3

# run_lb OUT_TIMES SEC [ENV...]: one whole `lipbench run`; appends "seconds peak_kB".
run_lb() {
  local times=$1 sec=$2
  shift 2
  local t0=$EPOCHREALTIME
  env "$@" /usr/bin/time -f "%M" -o "$work/rss" "$bin" run --model "$model" --audio "$work/a$sec.wav" \
    --template "$work/template.npy" --condition 2 --threads "$threads" --quiet --out "$work/lb$sec.npy"
  local t1=$EPOCHREALTIME
  echo "$($py -c "print($t1 - $t0)") $(cat "$work/rss")" >>"$times"
}

run_lb "$work/prime.times" 4  # puts the model's hash in the bench's cache
echo "lipbench: $bin ($("$bin" --version 2>/dev/null | head -1)); model $(($(stat -c %s "$model") / 1000000)) MB; $threads threads; $reps rounds"
echo "| audio | lipbench run, hash cached | hash not cached | forward alone | PyTorch forward only | speed-up (cached) | speed-up (not cached) | peak RSS |"
echo "|---|---|---|---|---|---|---|---|"
status=0
for sec in 4 20; do
  : >"$work/c.times"; : >"$work/u.times"; : >"$work/pt.times"
  for ((r = 0; r < reps; ++r)); do
    run_lb "$work/c.times" "$sec"
    run_lb "$work/u.times" "$sec" LIPBENCH_HASH_CACHE=0
    $py "$root/tools/reference_imitator.py" run --model "$model" --audio "$work/a$sec.wav" --template "$work/template.npy" \
      --condition 2 --threads "$threads" --time --out "$work/pt$sec.npy" | sed -n 's/forward: \([0-9.]*\) s.*/\1/p' >>"$work/pt.times"
  done
  LIPBENCH_PROFILE=1 "$bin" run --model "$model" --audio "$work/a$sec.wav" --template "$work/template.npy" --condition 2 \
    --threads "$threads" --quiet --out "$work/lb$sec.npy" 2>"$work/profile"
  $py - "$work" "$sec" <<'PY' || status=1
import re, sys, numpy as np
w, sec = sys.argv[1], int(sys.argv[2])
c, u = np.loadtxt(w + "/c.times", ndmin=2), np.loadtxt(w + "/u.times", ndmin=2)
pt = np.loadtxt(w + "/pt.times", ndmin=1)
fwd = sum(float(m) for m in re.findall(r"profile: .*\s([0-9.]+) ms", open(w + "/profile").read())) / 1000
med = lambda a: float(np.median(a))
rng = lambda a: "%.2f–%.2f" % (a.min(), a.max())
sc, su = med(pt) / med(c[:, 0]), med(pt) / med(u[:, 0])
print("| %d s | %.3f s (%s) | %.3f s (%s) | %.3f s | %.2f s (%s) | **%.2f×** (%s) | %.2f× | %d MB |" % (
    sec, med(c[:, 0]), rng(c[:, 0]), med(u[:, 0]), rng(u[:, 0]), fwd, med(pt), rng(pt), sc,
    " ".join("%.2f" % (p / l) for p, l in zip(pt, c[:, 0])), su, int(c[:, 1].max()) // 1024))
d = np.abs(np.load("%s/lb%d.npy" % (w, sec)).astype(np.float64) - np.load("%s/pt%d.npy" % (w, sec))).max()
print("  (%d s: whole process − forward = %.3f s cached, %.3f s not cached; max |lipbench − PyTorch| %.1e m)" % (
    sec, med(c[:, 0]) - fwd, med(u[:, 0]) - fwd, d), file=sys.stderr)
if sec == 4:
    ok = sc >= 3 and med(c[:, 0]) < 0.4
    print("  goal at 4 s (cached: ≥ 3× PyTorch's forward and < 0.4 s whole process): %s" % ("met" if ok else "MISSED"),
          file=sys.stderr)
    sys.exit(0 if ok else 1)
PY
done
# Memory is linear in the length: peak RSS at 4, 20 and 60 s (one cached run each).
: >"$work/rss.times"
for sec in 4 20 60; do run_lb "$work/rss.times" "$sec"; done
$py - "$work" <<'PY'
import sys, numpy as np
r = np.loadtxt(sys.argv[1] + "/rss.times", ndmin=2)
mb = r[:, 1] / 1024
print("peak RSS (hash cached): 4 s %.0f MB, 20 s %.0f MB, 60 s %.0f MB; %.2f MB per second of audio from 4 to 20 s, %.2f from 20 to 60 s; 60 s took %.2f s"
      % (mb[0], mb[1], mb[2], (mb[1] - mb[0]) / 16, (mb[2] - mb[1]) / 40, r[2, 0]))
PY
exit $status
