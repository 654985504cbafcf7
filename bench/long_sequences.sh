#!/usr/bin/env bash
# Long sequences through `lipbench eval` and `lipbench run` (issue #9, "Limits"): 1, 5 and 10
# minutes (10 min = 18 000 frames at 30 fps), no length limit, and peak RSS per length, which must
# grow linearly (streaming eval; chunked feature extractor, blocked attention and a KV-cached
# decoder in the runner).
#   bench/long_sequences.sh [WORK_DIR] [MINUTES...]      (default: 1 5 10; build first)
#   LIPBENCH_LONG_FULL=1 also runs the full-size Imitator (random weights, V = 5023); its encoder
#   attention is O(T²): about 20 TFLOP at 10 min, minutes of CPU.
# Prints one markdown row per command and length: frames, wall time, peak RSS, RSS per minute.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
bin=${LIPBENCH_BIN:-$root/build/bin/lipbench}
py=/usr/bin/python3
work=${1:-/tmp/lipbench-long}
shift || true
minutes=("$@")
((${#minutes[@]})) || minutes=(1 5 10)
[[ -x $bin ]] || { echo "build first: ./run.sh build" >&2; exit 2; }
mkdir -p "$work"
export LIPBENCH_NO_PROGRESS=1

$py - "$work" "${minutes[@]}" <<'PY'
import sys, wave, numpy as np, os
w = sys.argv[1]
np.save(w + "/tpl1000.npy", np.zeros((1000, 3), np.float32))
np.save(w + "/tpl5023.npy", np.zeros((5023, 3), np.float32))
rng = np.random.default_rng(0)
for m in map(int, sys.argv[2:]):
    path = "%s/a%dm.wav" % (w, m)
    if os.path.exists(path):
        continue
    n = 16000 * 60 * m
    t = np.arange(n) / 16000.0
    x = 0.3 * np.sin(2 * np.pi * 180 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)) + 0.05 * rng.standard_normal(n)
    with wave.open(path, "wb") as f:
        f.setnchannels(1); f.setsampwidth(2); f.setframerate(16000)
        f.writeframes(np.clip(np.round(x * 32768), -32768, 32767).astype("<i2").tobytes())
PY
if [[ ${LIPBENCH_LONG_FULL:-0} == 1 && ! -f $work/full.safetensors ]]; then
  $py "$root/tools/reference_imitator.py" random --preset full --seed 0 --out "$work/full.safetensors" >/dev/null
fi

echo "| command | length | frames | wall | peak RSS | RSS / min |"
echo "|---|---|---|---|---|---|"
row() {  # name minutes frames time_file
  read -r s kb <"$4"
  printf '| %s | %d min | %d | %.1f s | %d MB | %.1f MB |\n' "$1" "$2" "$3" "$s" $((kb / 1024)) \
    "$(echo "$kb $2" | awk '{print $1 / 1024 / $2}')"
}
frames() { $py -c "import numpy as np, sys; print(np.load(sys.argv[1], mmap_mode='r').shape[0])" "$1"; }
for m in "${minutes[@]}"; do
  d=$work/eval$m
  [[ -d $d/data ]] || $py "$here/make_eval_data.py" "$d" --sequences 1 --seconds $((60 * m)) >/dev/null
  /usr/bin/time -f "%e %M" -o "$work/t" "$bin" eval --data "$d/data" --pred "$d/pred" --metrics all --quiet \
    --json "$d/metrics.json" >/dev/null
  row "eval (V = 5023, gt 60 fps, pred 30 fps)" "$m" "$(frames "$d"/pred/*.npy)" "$work/t"
  /usr/bin/time -f "%e %M" -o "$work/t" "$bin" run --model "$root/tools/models/imitator_tiny.safetensors" \
    --audio "$work/a${m}m.wav" --template "$work/tpl1000.npy" --condition 0 --quiet --force --out "$work/tiny$m.npy"
  row "run, tiny Imitator (V = 1000)" "$m" "$(frames "$work/tiny$m.npy")" "$work/t"
  if [[ ${LIPBENCH_LONG_FULL:-0} == 1 ]]; then
    /usr/bin/time -f "%e %M" -o "$work/t" "$bin" run --model "$work/full.safetensors" --audio "$work/a${m}m.wav" \
      --template "$work/tpl5023.npy" --condition 2 --quiet --force --out "$work/full$m.npy"
    row "run, full Imitator (V = 5023)" "$m" "$(frames "$work/full$m.npy")" "$work/t"
  fi
  rm -rf "$d/pred" "$d/data"  # gigabytes at 10 min
done
