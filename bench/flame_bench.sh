#!/usr/bin/env bash
# FLAME parameters against the vertex files they stand for, as a user runs eval (issue #26, item 5):
#   bench/flame_bench.sh [LIPBENCH] [WORK_DIR] [SEQUENCES] [FRAMES]
# bench/make_flame_bench.py writes a 3D MEAD-sized set (default 400 sequences of 100 frames at
# 25 fps, V = 5023: 40 000 frames, 2.3 GB of float32 vertices against 63 MB of parameters) as
# 3dmead parameter files and as vertex files. The same eval (--metrics mve,lip_max) then scores
#   vertex  --pred <vertex files>                  (a copy of the ground truth's files: distinct files)
#   params  --pred <parameter files> --pred-params 3dmead --flame-model <synthetic generic_model.pkl>
# each with a warm page cache (every file read once before; all warm runs first) and a cold one
# (drop_caches, when writable; after the warm runs), at --threads 1 and 2, and prints wall and user+sys CPU (/usr/bin/time) with the load.
# The FLAME layer's throughput is frames / (CPU of params - CPU of vertex), warm cache, one thread:
# the conversion's own cost, reading and scoring excluded.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${1:-$here/../build/bin/lipbench}
W=${2:-/tmp/lipbench-flame-bench}
NSEQ=${3:-400}
NFR=${4:-100}
# shellcheck source=bench/timed.sh
source "$here/timed.sh"
mkdir -p "$W"
if [[ ! -f "$W/set/done.$NSEQ.$NFR" ]]; then
  rm -rf "$W/set"
  /usr/bin/python3 "$here/make_flame_bench.py" "$W/set" "$NSEQ" "$NFR"
  cp -r "$W/set/data" "$W/set/vpred"
  rm -f "$W/set/vpred/template.obj"
  touch "$W/set/done.$NSEQ.$NFR"
fi
printf '%s\n' 0 1 2 3 4 5 6 7 8 9 10 > "$W/lips.txt"
common=(eval --data "$W/set/data" --data-fps 25 --pred-fps 25 --subject S01 --regions "$W/lips.txt" --lip-pair 0,1
        --metrics mve,lip_max --quiet)
vertex=(--pred "$W/set/vpred")
params=(--pred "$W/set/params" --pred-params 3dmead --flame-model "$W/set/flame/generic_model.pkl")
cold() { sync; echo 1 > /proc/sys/vm/drop_caches 2>/dev/null; }
echo "frames: $((NSEQ * NFR)) ($NSEQ sequences x $NFR); $(du -sh "$W/set/vpred" | cut -f1) of vertex files, $(du -sh "$W/set/params" | cut -f1) of parameters"
# Warm runs first, all of them (both kinds' files read once before: the model's hash cached, the
# page cache holding them), then the cold ones, each after drop_caches (when writable).
"$bin" "${common[@]}" "${params[@]}" --json "$W/warmup.json" >/dev/null 2>&1
"$bin" "${common[@]}" "${vertex[@]}" --json "$W/warmup.json" >/dev/null 2>&1
for threads in 1 2; do
  for kind in vertex params; do
    if [[ $kind == vertex ]]; then args=("${vertex[@]}"); else args=("${params[@]}"); fi
    timed "$kind.warm.$threads" "$bin" "${common[@]}" "${args[@]}" --threads "$threads" --json "$W/$kind.json"
    printf '%-7s threads %d warm: %7.2f s wall %7.2f s CPU   (load %s)\n' "$kind" "$threads" "$WALL" "$CPU" "$(cut -d' ' -f1 /proc/loadavg)"
    [[ $threads == 1 ]] && printf -v "cpu_$kind" '%s' "$CPU"
  done
done
for threads in 1 2; do
  for kind in vertex params; do
    if [[ $kind == vertex ]]; then args=("${vertex[@]}"); else args=("${params[@]}"); fi
    if cold; then
      timed "$kind.cold.$threads" "$bin" "${common[@]}" "${args[@]}" --threads "$threads" --json "$W/$kind.cold.json"
      printf '%-7s threads %d cold: %7.2f s wall %7.2f s CPU   (load %s)\n' "$kind" "$threads" "$WALL" "$CPU" "$(cut -d' ' -f1 /proc/loadavg)"
    fi
  done
done
# Storage of a given speed: the cold runs again with the disk's reads throttled (cgroup v1 blkio,
# blkio.throttle.read_bps_device, or v2 io.max), for the storage a user's data set lives on: a hard
# disk or network file system (~200 MB/s), a SATA SSD (~500 MB/s), NVMe (2-3.5 GB/s). Skipped
# where neither can be written (not root, no such controller) or the set is not on a plain disk.
dev=$(stat -c '%d' "$W/set/vpred" 2>/dev/null || true)
majmin=""
[[ -n $dev ]] && majmin="$((dev >> 8)):$((dev & 255))"
if [[ -n $majmin && -e /sys/dev/block/$majmin/partition ]]; then  # a partition: its disk's device
  majmin=$(cat "$(readlink -f "/sys/dev/block/$majmin")/../dev" 2>/dev/null || true)
fi
cg=""
if [[ -n $majmin && -w /sys/fs/cgroup/blkio ]]; then
  cg=/sys/fs/cgroup/blkio/lipbench-flame-bench
  mkdir -p "$cg" 2>/dev/null && limit() { echo "$majmin $1" > "$cg/blkio.throttle.read_bps_device"; } || cg=""
elif [[ -n $majmin && -w /sys/fs/cgroup/cgroup.subtree_control ]] && grep -qw io /sys/fs/cgroup/cgroup.controllers; then
  cg=/sys/fs/cgroup/lipbench-flame-bench
  mkdir -p "$cg" 2>/dev/null && limit() { echo "$majmin rbps=$1" > "$cg/io.max"; } || cg=""
fi
if [[ -n $cg ]] && cold; then
  echo "storage throttled to a read speed (cold cache, 2 threads; device $majmin):"
  for mbps in 200 500 1000 2000 3500; do
    limit $((mbps * 1000000))
    for kind in vertex params; do
      if [[ $kind == vertex ]]; then args=("${vertex[@]}"); else args=("${params[@]}"); fi
      cold
      timed "$kind.throttled.$mbps" bash -c 'echo $$ > "$0/cgroup.procs" && exec "$@"' "$cg" "$bin" "${common[@]}" "${args[@]}" \
        --threads 2 --json "$W/$kind.throttled.json"
      printf '%-7s %5d MB/s: %7.2f s wall %7.2f s CPU\n' "$kind" "$mbps" "$WALL" "$CPU"
    done
  done
  limit 0
  rmdir "$cg" 2>/dev/null || true
fi
awk -v f=$((NSEQ * NFR)) -v p="$cpu_params" -v v="$cpu_vertex" \
  'BEGIN { printf "FLAME layer: %.0f frames/s per core (frames / (params CPU - vertex CPU), one thread, warm)\n", f / (p - v) }'
