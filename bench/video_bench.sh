#!/usr/bin/env bash
# `plot video` speed (bench/RESULTS.md, "Videos"): the demo's mini sequence and a VOCASET-sized one.
#   bench/video_bench.sh [LIPBENCH_BINARY (default build/bin/lipbench)] [WORK_DIR (default /tmp/lipbench-video-bench)]
# Prepares once (kept in WORK_DIR for later runs):
#   mini: `synth --preset mini` + ridge predictions of the test split (`leaderboard --methods ridge`),
#         sequence SynthTalk_000006_TA_sentence21 (the demo's: 170 GT frames at 60 fps, V = 1000, 85 aligned);
#   full: `synth --preset full` (VOCASET's scale, 5.2 GB on disk), sequence SynthTalk_000009_TA_sentence01
#         (228 GT frames at 60 fps = 3.8 s, V = 5023) with one prediction at 30 fps made by numpy:
#         the ground truth's every other frame + N(0, 0.5 mm) noise (seed 0).
# Then renders each at 1280x640 (the default size) RUNS times (default 2) and prints, per run, wall and
# user+sys CPU (/usr/bin/time), the frames written and frames/s (frames / wall), with `uptime`'s load.
# LIPBENCH_RENDER_PLUGIN works as for lipbench (to time another build's plugin).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=$(realpath "${1:-$root/build/bin/lipbench}")
work=${2:-/tmp/lipbench-video-bench}
runs=${RUNS:-2}
py=/usr/bin/python3
mkdir -p "$work"
cd "$work"
if [[ ! -e mini/.done ]]; then
  "$bin" synth --preset mini --out mini/data --force -q
  "$bin" leaderboard --data mini/data --split test --methods ridge --out mini/lb --quiet
  touch mini/.done
fi
if [[ ! -e full/.done ]]; then
  "$bin" synth --preset full --out full/data --force -q
  mkdir -p full/pred
  "$py" - <<'PY'
import pickle, numpy as np
idx = pickle.load(open("full/data/subj_seq_to_idx.pkl", "rb"), encoding="latin1")["SynthTalk_000009_TA"]["sentence01"]
v = np.load("full/data/data_verts.npy", mmap_mode="r")
g = np.asarray(v[[idx[k] for k in sorted(idx)]], dtype=np.float32)
p = g[::2] + np.random.default_rng(0).normal(0, 0.0005, size=g[::2].shape).astype(np.float32)
np.save("full/pred/SynthTalk_000009_TA_sentence01.npy", p.reshape(len(p), -1))
PY
  touch full/.done
fi

run() {  # NAME DATA PRED SEQUENCE
  local name=$1 i line frames
  for ((i = 1; i <= runs; i++)); do
    echo "$name run $i: load $(uptime | sed 's/.*load average: //')"
    /usr/bin/time -f "%e %U %S" -o time.txt "$bin" plot video --data "$2" --pred "$3" --sequence "$4" --names bench \
      --out "$work/$name.mp4" > out.txt
    line=$(cat out.txt)
    frames=$(sed -n 's/.*(\([0-9]*\) frames.*/\1/p' out.txt)
    read -r wall user sys < time.txt
    awk -v n="$name" -v f="$frames" -v w="$wall" -v u="$user" -v s="$sys" -v l="$line" \
      'BEGIN { printf "%s: %d frames, wall %.2f s, CPU %.2f s (user %.2f + sys %.2f), %.1f frames/s\n  %s\n", n, f, w, u + s, u, s, f / w, l }'
  done
}
run mini mini/data mini/lb/work/ridge_test SynthTalk_000006_TA_sentence21
run full full/data full/pred SynthTalk_000009_TA_sentence01
