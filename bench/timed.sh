# Sourced by the bench scripts that time whole processes (shard_bench.sh, shard_run_bench.sh).
# timed LABEL CMD...: runs CMD under /usr/bin/time into "$W/time.LABEL" (W: the script's work
# folder); sets WALL (elapsed seconds) and CPU (user + sys seconds, two decimals).
timed() {
  local label=$1; shift
  /usr/bin/time -f "%e %U %S" -o "$W/time.$label" "$@"
  read -r WALL U S < "$W/time.$label"
  CPU=$(awk -v u="$U" -v s="$S" 'BEGIN { printf "%.2f", u + s }')
}
