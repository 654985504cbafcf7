#!/usr/bin/env bash
# Which checks a fuzz corpus reaches: replays build-fuzz/corpus/<target> (no fuzzing, -runs=0)
# with LIPBENCH_FUZZ_PRINT_ERRORS=1 and counts the distinct lipbench error reasons, numbers and
# quoted names folded ("N", 'X'). Used for docs/RELIABILITY.md's bad-input table.
#   fuzz/tally_errors.sh fuzz_npy [build-dir]
set -euo pipefail
t=$1
B=${2:-$(cd "$(dirname "$0")/.." && pwd)/build-fuzz}
LIPBENCH_FUZZ_PRINT_ERRORS=1 "$B/bin/$t" -runs=0 "$B/corpus/$t" 2>&1 | grep -a '^lipbench-error: ' |
  sed -E "s/^lipbench-error: //; s/'[^']*'/'X'/g; s/[0-9]+/N/g" | LC_ALL=C tr -c '[:print:]\n' '?' |
  sort | uniq -c | sort -rn
