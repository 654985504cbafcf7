#!/usr/bin/env bash
# tools/slurm/run_eval.sh: `lipbench run` + `lipbench eval` of one split over a Slurm job array,
# merged exactly into what one unsharded run + eval writes (docs/SCALE.md "Slurm").
#
#   LIPBENCH=/path/to/lipbench DATA=/shared/vocaset MODEL=/shared/imitator.safetensors \
#   OUT=/shared/out/imitator SHARDS=8 tools/slurm/run_eval.sh
#
# Run it on the login node: it submits four jobs and prints their ids; each waits for the one before
# (--dependency=afterok, so a failed task stops the chain):
#   1. run   (array 0..SHARDS-1) lipbench run --model MODEL --data DATA --split SPLIT --shard auto --out OUT/pred
#   2. run-merge                 lipbench merge OUT/pred/run.shard-*.json --json OUT/pred/run.json
#   3. eval  (array 0..SHARDS-1) lipbench eval --data DATA --pred OUT/pred --split SPLIT --shard auto
#                                              --json OUT/eval/eval.shard-K.json
#   4. eval-merge                lipbench merge OUT/eval/eval.shard-*.json --json OUT/eval.json
# Without MODEL, PRED names predictions already there and only 3 and 4 are submitted.
# A failed task is run again with its shard given (not `sbatch --array=K`, which would make it shard
# 1/1), by hand or as a job, with the same environment; every shard writes only its own files,
# atomically, so this is safe. Then the merge stage:
#   LIPBENCH_SLURM_STAGE=eval LIPBENCH_SHARD=3/8 sbatch --export=ALL tools/slurm/run_eval.sh
#   LIPBENCH_SLURM_STAGE=eval-merge tools/slurm/run_eval.sh
#
# Environment (the jobs get the submitter's environment, sbatch --export=ALL):
#   LIPBENCH     the lipbench executable, a path every node can run (default: `lipbench` on PATH)
#   DATA         the dataset folder (required)
#   SPLIT        the split (default: test)
#   MODEL        the model file for `lipbench run` (optional: without it, PRED is evaluated)
#   PRED         the predictions folder to evaluate when there is no MODEL
#   OUT          the output folder, on a file system every node sees (required)
#   SHARDS       the number of array tasks (default: 4)
#   RUN_ARGS     more flags for `lipbench run` (e.g. "--condition 2 --threads 4"), split on spaces
#   EVAL_ARGS    more flags for `lipbench eval` (e.g. "--metrics lip_sync,lip_max")
#   SBATCH_ARGS  more flags for every sbatch (e.g. "--partition=gpu --time=01:00:00 --cpus-per-task=4")
#   WAIT=1       wait for the last job and exit with its status (0 when every job completed)
#   WAIT_TIMEOUT seconds to wait with WAIT=1 (default: 86400)
#   LIPBENCH_SHARD  K/N for a stage run again by hand (default: auto, the array task's shard)
# Outputs: OUT/pred/ (the predictions, run.json), OUT/eval.json, OUT/eval/ (the shards' JSON),
# OUT/logs/ (one log per job and task).
set -euo pipefail

die() {
  echo "run_eval.sh: $*" >&2
  exit 2
}

LIPBENCH=${LIPBENCH:-lipbench}
SPLIT=${SPLIT:-test}
SHARDS=${SHARDS:-4}
read -r -a run_args <<<"${RUN_ARGS:-}"
read -r -a eval_args <<<"${EVAL_ARGS:-}"

stage=${LIPBENCH_SLURM_STAGE:-submit}
case "$stage" in
  run)
    exec "$LIPBENCH" run --model "$MODEL" --data "$DATA" --split "$SPLIT" --shard "${LIPBENCH_SHARD:-auto}" --out "$OUT/pred" \
      "${run_args[@]}"
    ;;
  run-merge)
    shopt -s nullglob
    records=("$OUT"/pred/run.shard-*.json)
    ((${#records[@]})) || die "$OUT/pred: no shard records (run.shard-*.json)"
    exec "$LIPBENCH" merge "${records[@]}" --json "$OUT/pred/run.json"
    ;;
  eval)
    # The shard's own file name: LIPBENCH_SHARD, or the task's shard (pipeline/shard.hpp:
    # K = (ID - MIN) / STEP + 1, N = COUNT).
    if [[ -n ${LIPBENCH_SHARD:-} ]]; then
      [[ $LIPBENCH_SHARD =~ ^([0-9]+)/([0-9]+)$ ]] || die "LIPBENCH_SHARD: expected K/N, got '$LIPBENCH_SHARD'"
      k=$((10#${BASH_REMATCH[1]})) n=$((10#${BASH_REMATCH[2]}))
    else
      [[ -n ${SLURM_ARRAY_TASK_ID:-} ]] || die "not a task of a Slurm job array: set LIPBENCH_SHARD=K/N"
      k=$(((SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN) / ${SLURM_ARRAY_TASK_STEP:-1} + 1)) n=$SLURM_ARRAY_TASK_COUNT
    fi
    name=$(printf 'eval.shard-%04d-of-%04d.json' "$k" "$n")
    mkdir -p "$OUT/eval"
    exec "$LIPBENCH" eval --data "$DATA" --pred "$PRED" --split "$SPLIT" --shard "${LIPBENCH_SHARD:-auto}" \
      --json "$OUT/eval/$name" "${eval_args[@]}"
    ;;
  eval-merge)
    shopt -s nullglob
    shards=("$OUT"/eval/eval.shard-*.json)
    ((${#shards[@]})) || die "$OUT/eval: no shard results (eval.shard-*.json)"
    exec "$LIPBENCH" merge "${shards[@]}" --json "$OUT/eval.json"
    ;;
  submit) ;;
  *) die "LIPBENCH_SLURM_STAGE: unknown stage '$stage'" ;;
esac

# ---- submit (on the login node) ----
[[ -n ${DATA:-} ]] || die "DATA: not set (the dataset folder)"
[[ -n ${OUT:-} ]] || die "OUT: not set (the output folder)"
[[ $SHARDS =~ ^[1-9][0-9]*$ ]] || die "SHARDS: expected a positive number of array tasks, got '$SHARDS'"
# shellcheck source=tools/slurm/submit_common.sh
source "$(dirname "${BASH_SOURCE[0]}")/submit_common.sh"
resolve_lipbench
if [[ -n ${MODEL:-} ]]; then
  PRED=$OUT/pred
elif [[ -z ${PRED:-} ]]; then
  die "MODEL or PRED: set one (the model to run, or the predictions to evaluate)"
fi
script=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/$(basename "${BASH_SOURCE[0]}")
mkdir -p "$OUT/logs" "$OUT/eval"
export LIPBENCH DATA SPLIT MODEL PRED OUT RUN_ARGS EVAL_ARGS
last_array=$((SHARDS - 1))

jobs=()
dep=""
if [[ -n ${MODEL:-} ]]; then
  run_job=$(submit "$script" run "" --array=0-"$last_array" --output="$OUT/logs/run-%A_%a.out")
  merge_job=$(submit "$script" run-merge "$run_job" --output="$OUT/logs/run-merge-%j.out")
  jobs+=("$run_job" "$merge_job")
  dep=$merge_job
  echo "run: job $run_job (array 0-$last_array), run-merge: job $merge_job"
fi
eval_job=$(submit "$script" eval "$dep" --array=0-"$last_array" --output="$OUT/logs/eval-%A_%a.out")
final_job=$(submit "$script" eval-merge "$eval_job" --output="$OUT/logs/eval-merge-%j.out")
jobs+=("$eval_job" "$final_job")
echo "eval: job $eval_job (array 0-$last_array), eval-merge: job $final_job -> $OUT/eval.json"
echo "jobs: ${jobs[*]}"

[[ ${WAIT:-0} == 1 ]] || exit 0
wait_for_jobs "$(IFS=,; echo "${jobs[*]}")" "$OUT/eval.json" "$OUT/logs"
