#!/usr/bin/env bash
# The main job, run by `./run.sh demo`: lipbench on the embedded default data.
# Usage: tools/demo.sh LIPBENCH_BINARY OUT_DIR
set -euo pipefail
bin=$1
out=$2
mkdir -p "$out"
echo "demo: lipbench $("$bin" --version)"
