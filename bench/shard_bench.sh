#!/bin/bash
# Sharded eval against the unsharded one, whole process (docs/SCALE.md): on a generated
# VOCASET-sized set (bench/make_eval_data.py, V = 5023), times the unsharded `eval --json`, then
# 2 and 4 shards run as concurrent processes and one after another, and the merge's own cost;
# checks that every merged JSON equals the unsharded one byte for byte apart from the line of
# lipbench.command. Prints a Markdown table (wall time, CPU time = user + sys of every process,
# /usr/bin/time), with the load average before and after.
#
#   bench/shard_bench.sh [BIN]                      # BIN default build/bin/lipbench
#   SEQUENCES=64 SECONDS_PER_SEQUENCE=3 OUT=/tmp/lipbench-shard-bench EVAL_ARGS="--protocol 3diface" bench/shard_bench.sh
#
# The defaults (64 sequences of 3 s, about 1 GB of .npy; `--protocol 3diface`, whose DTW face
# error is quadratic in the frames) make eval compute-bound for several seconds of CPU, so that
# the split of the work shows; EVAL_ARGS="" times the default metrics, which read the arrays at
# page-cache speed.
#
# Threads: the unsharded run and each sequential shard use every core (`--threads` = nproc);
# each of N concurrent shards uses max(1, nproc / N), so that the processes share the cores
# rather than oversubscribe them. The data is generated once into OUT and kept; the first
# (untimed) run warms the page cache.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=$(realpath "${1:-build/bin/lipbench}")
OUT=${OUT:-/tmp/lipbench-shard-bench}
SEQ=${SEQUENCES:-64}
SECS=${SECONDS_PER_SEQUENCE:-3}
read -r -a EXTRA <<< "${EVAL_ARGS---protocol 3diface}"
PY=/usr/bin/python3
CORES=$(nproc)
[ -x "$BIN" ] || { echo "shard_bench.sh: $BIN is not an executable (build the lipbench target)" >&2; exit 2; }
if [ ! -f "$OUT/.done-$SEQ-$SECS" ]; then
  rm -rf "$OUT"
  "$PY" bench/make_eval_data.py "$OUT" --sequences "$SEQ" --seconds "$SECS" >&2
  touch "$OUT/.done-$SEQ-$SECS"
fi
W="$OUT/work"
rm -rf "$W" && mkdir -p "$W"
EVAL=("$BIN" eval --data "$OUT/data" --pred "$OUT/pred" --quiet "${EXTRA[@]}")

# timed LABEL CMD...: WALL and CPU of one run (bench/timed.sh)
source bench/timed.sh
# same A B: byte-identical but for the first lipbench.command line
same() {
  cmp -s <(sed '0,/^    "command": /{/^    "command": /d}' "$1") <(sed '0,/^    "command": /{/^    "command": /d}' "$2") && echo yes || echo NO
}

LOAD_BEFORE=$(uptime | sed 's/.*load average: //')
"${EVAL[@]}" --threads "$CORES" --json "$W/warm.json"  # page cache
timed whole "${EVAL[@]}" --threads "$CORES" --json "$W/whole.json"
ROWS="| unsharded | 1 | $WALL | $CPU | – | – | – |"$'\n'
for N in 2 4; do
  T=$(( CORES / N )); [ "$T" -ge 1 ] || T=1
  shards=()
  for K in $(seq 1 "$N"); do shards+=("$W/c$N-$K.json"); done
  # concurrent: N processes at once, the wall time of the group
  timed "conc$N" bash -c '
    bin=$1; n=$2; t=$3; w=$4; shift 4
    for k in $(seq 1 "$n"); do "$@" --threads "$t" --shard "$k/$n" --json "$w/c$n-$k.json" & done
    wait' _ "$BIN" "$N" "$T" "$W" "${EVAL[@]}"
  CW=$WALL CC=$CPU
  timed "merge$N" "$BIN" merge "${shards[@]}" --json "$W/m$N.json" --quiet
  ROWS+="| $N shards, concurrent (--threads $T each) | $N | $CW | $CC | $WALL | $CPU | $(same "$W/whole.json" "$W/m$N.json") |"$'\n'
  # sequential: one after another, every core each
  timed "seq$N" bash -c '
    n=$1; c=$2; w=$3; shift 3
    for k in $(seq 1 "$n"); do "$@" --threads "$c" --shard "$k/$n" --json "$w/s$n-$k.json"; done' _ "$N" "$CORES" "$W" "${EVAL[@]}"
  SW=$WALL SC=$CPU
  seqs=()
  for K in $(seq "$N" -1 1); do seqs+=("$W/s$N-$K.json"); done  # given last shard first
  timed "mergeseq$N" "$BIN" merge "${seqs[@]}" --json "$W/ms$N.json" --quiet
  ROWS+="| $N shards, one after another (--threads $CORES) | $N | $SW | $SC | $WALL | $CPU | $(same "$W/whole.json" "$W/ms$N.json") |"$'\n'
done
LOAD_AFTER=$(uptime | sed 's/.*load average: //')

echo "shard_bench: eval ${EXTRA[*]} on $SEQ sequences of ${SECS} s (V = 5023), $CORES cores, $("$BIN" --version), $(git rev-parse --short HEAD 2>/dev/null || echo '?')"
echo "load average before: $LOAD_BEFORE; after: $LOAD_AFTER"
echo
echo "| run | processes | wall s | CPU s (user+sys) | merge wall s | merge CPU s | merged == unsharded |"
echo "|---|---|---|---|---|---|---|"
printf "%s" "$ROWS"
if grep -q "| NO |" <<<"$ROWS"; then
  echo "shard_bench.sh: a merged JSON differs from the unsharded one (see $W)" >&2
  exit 1
fi
