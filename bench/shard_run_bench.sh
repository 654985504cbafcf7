#!/usr/bin/env bash
# Sharded `lipbench run --data D --split S` against the unsharded one, whole process (docs/SCALE.md
# "Sharded runs and sweeps"): times the unsharded run, then 2 and 4 shards as concurrent processes
# into one folder, and the merge of their records (`lipbench merge DIR/run.shard-*.json --json
# DIR/run.json`); checks that the shards wrote the unsharded run's .npy files byte for byte (cmp),
# no other file, and that the merged run.json is the unsharded one but for its "command" line.
# Prints a Markdown table (wall time; CPU time = user + sys of every process, /usr/bin/time) with
# the load average before and after.
#
#   bench/shard_run_bench.sh [BIN]                 # BIN default build/bin/lipbench
#   MODEL=full.safetensors DATA=/data/vocaset SPLIT=test OUT=/tmp/x bench/shard_run_bench.sh
#
# Defaults: the committed tiny Imitator model (tools/models) on `lipbench synth --preset mini`'s
# train split (40 sequences, V = 1000), generated once into OUT. RULE=seen-self-unseen-all runs
# that condition rule (several files per unseen subject's sequence). Threads: the unsharded run
# uses every core; each of N concurrent shards max(1, nproc / N), so that the processes share the
# cores rather than oversubscribe them. A first, untimed run warms the page cache and the model's
# hash cache. Without a `lipbench merge` that knows run records, the merge columns say so and the
# .npy files are still checked.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=$(realpath "${1:-build/bin/lipbench}")
OUT=${OUT:-/tmp/lipbench-shard-run-bench}
MODEL=$(realpath "${MODEL:-tools/models/imitator_tiny.safetensors}")
SPLIT=${SPLIT:-train}
CORES=$(nproc)
[ -x "$BIN" ] || { echo "shard_run_bench.sh: $BIN is not an executable (build the lipbench target)" >&2; exit 2; }
mkdir -p "$OUT"
if [ -z "${DATA:-}" ]; then
  DATA=$OUT/mini
  [ -f "$DATA/.done" ] || { rm -rf "$DATA"; "$BIN" synth --preset mini --out "$DATA" -q; touch "$DATA/.done"; }
fi
export LIPBENCH_NO_PROGRESS=1
W=$OUT/work
rm -rf "$W" && mkdir -p "$W"
RUN=("$BIN" run --model "$MODEL" --data "$DATA" --split "$SPLIT" --quiet)
[ -n "${RULE:-}" ] && RUN+=(--condition-rule "$RULE")

# timed LABEL CMD...: WALL and CPU of one run (bench/timed.sh)
source bench/timed.sh
# same_npy A B: B holds exactly A's .npy files, each byte for byte (cmp)
same_npy() {
  [ "$(cd "$1" && ls -1 *.npy)" = "$(cd "$2" && ls -1 *.npy)" ] || { echo NO; return; }
  for f in "$1"/*.npy; do cmp -s "$f" "$2/$(basename "$f")" || { echo NO; return; }; done
  echo yes
}
# same_record A B: the two run.json equal but for the "command" line
same_record() {
  cmp -s <(grep -v '^    "command": ' "$1") <(grep -v '^    "command": ' "$2") && echo yes || echo NO
}

LOAD_BEFORE=$(uptime | sed 's/.*load average: //')
"${RUN[@]}" --threads "$CORES" --out "$W/warm"
timed whole "${RUN[@]}" --threads "$CORES" --out "$W/whole"
FILES=$(ls -1 "$W/whole"/*.npy | wc -l)
ROWS="| unsharded (--threads $CORES) | 1 | $WALL | $CPU | – | – | – | – |"$'\n'
for N in 2 4; do
  T=$(( CORES / N )); [ "$T" -ge 1 ] || T=1
  timed "conc$N" bash -c '
    n=$1; t=$2; out=$3; shift 3
    for k in $(seq 1 "$n"); do "$@" --threads "$t" --shard "$k/$n" --out "$out" & done
    wait' _ "$N" "$T" "$W/c$N" "${RUN[@]}"
  CW=$WALL CC=$CPU
  NPY=$(same_npy "$W/whole" "$W/c$N")
  # the merge, records given last shard first
  mapfile -t recs < <(ls -1r "$W/c$N"/run.shard-*-of-*.json)
  if /usr/bin/time -f "%e %U %S" -o "$W/time.merge$N" "$BIN" merge "${recs[@]}" --json "$W/c$N/run.json" --quiet \
       2> "$W/merge$N.err"; then
    read -r MW U S < "$W/time.merge$N"
    MC=$(awk -v u="$U" -v s="$S" 'BEGIN { printf "%.2f", u + s }')
    REC=$(same_record "$W/whole/run.json" "$W/c$N/run.json")
  else
    MW="n/a" MC="n/a" REC="n/a: $(head -c 120 "$W/merge$N.err" | tr '\n|' '  ')"
  fi
  ROWS+="| $N shards, concurrent (--threads $T each) | $N | $CW | $CC | $MW | $MC | $NPY | $REC |"$'\n'
done
LOAD_AFTER=$(uptime | sed 's/.*load average: //')

echo "shard_run_bench: run $(basename "$MODEL") on $DATA split $SPLIT${RULE:+ (rule $RULE)}, $FILES files, $CORES cores, $("$BIN" --version 2>/dev/null | head -1), $(git rev-parse --short HEAD 2>/dev/null || echo '?')"
echo "load average before: $LOAD_BEFORE; after: $LOAD_AFTER"
echo
echo "| setup | processes | wall s | CPU s | merge wall s | merge CPU s | .npy identical (cmp) | run.json identical but command |"
echo "|---|---|---|---|---|---|---|---|"
printf "%s" "$ROWS"
