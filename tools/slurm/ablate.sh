#!/usr/bin/env bash
# tools/slurm/ablate.sh: the Imitator paper's adaptation ablation (`lipbench ablate refs|stages`,
# Table 1 / Table 2) of one subject and seed over a Slurm job array, merged exactly into the tables
# the unsharded sweep writes (docs/SCALE.md "Slurm", "Sharded runs and sweeps").
#
#   LIPBENCH=/path/to/lipbench MODEL=/shared/imitator.safetensors DATA=/shared/vocaset \
#   SUBJECT=FaceTalk_170731_00024_TA SEED=0 OUT=/shared/abl/00024_seed0 tools/slurm/ablate.sh
#
# Run it on the login node: it submits two jobs and prints their ids (last line `jobs: ID ID`):
#   1. ablate (array 0..SHARDS-1)  lipbench ablate TABLE --model MODEL --data DATA --subject SUBJECT
#                                  --seed SEED ABLATE_ARGS --shard auto --out OUT --quiet
#   2. ablate-merge                lipbench merge OUT/ablation.shard-*.json --json OUT/table1.json
#                                  --markdown OUT/table1.md --csv OUT/table1.csv --latex OUT/table1.tex
#                                  (table2.json for stages), --dependency=afterok on the array
# The shards split the sweep's adaptation jobs (refs: one per reference count; stages: the initial
# style and the two-stage adaptation), so SHARDS beyond their number leaves tasks with nothing to do
# (they still succeed). The paper's sweep over subjects and seeds is one submission per pair:
#   for s in $SUBJECTS; do for seed in 0 1 2; do SUBJECT=$s SEED=$seed OUT=/shared/abl/${s}_$seed tools/slurm/ablate.sh; done; done
# A failed task is run again with its shard named, not with `sbatch --array=K` (a one-task array
# is shard 1/1 to --shard auto): LIPBENCH_SLURM_STAGE=ablate LIPBENCH_SHARD=3/4 sbatch --export=ALL
# tools/slurm/ablate.sh, then LIPBENCH_SLURM_STAGE=ablate-merge tools/slurm/ablate.sh. Every
# shard writes only its own files, atomically, so running one again is safe.
#
# Environment (the jobs get the submitter's environment, sbatch --export=ALL):
#   LIPBENCH     the lipbench executable, a path every node can run (default: `lipbench` on PATH)
#   MODEL        the Imitator model file (required)
#   DATA         the dataset holding the subject's sequences with audio (required)
#   SUBJECT      the subject to adapt to (required)
#   SEED         the seed of the reference draw and the shuffle (default: 0)
#   TABLE        refs (Table 1, default) or stages (Table 2)
#   OUT          the output folder, on a file system every node sees (required)
#   SHARDS       the number of array tasks (default: 4 for refs, 2 for stages: one adaptation each)
#   LIPBENCH_SHARD  K/N for the ablate stage run again by hand (default: auto, the array task's shard)
#   ABLATE_ARGS  more flags for `lipbench ablate` (e.g. "--refs 1,4,10,20 --threads 2"), split on spaces
#   SBATCH_ARGS  more flags for every sbatch (e.g. "--time=02:00:00 --cpus-per-task=2")
#   WAIT=1       wait for the jobs and exit 0 when the merged table was written
#   WAIT_TIMEOUT seconds to wait with WAIT=1 (default: 86400)
# Outputs: OUT/table1.{json,md,csv,tex} (or table2.*), OUT/pred/, OUT/results/, OUT/logs/ (the
# rows', as the unsharded sweep writes them), OUT/ablation.shard-*.json, OUT/slurm/ (the jobs' logs).
set -euo pipefail

die() {
  echo "ablate.sh: $*" >&2
  exit 2
}

LIPBENCH=${LIPBENCH:-lipbench}
TABLE=${TABLE:-refs}
SEED=${SEED:-0}
case "$TABLE" in
  refs) table_file=table1.json default_shards=4 ;;
  stages) table_file=table2.json default_shards=2 ;;
  *) die "TABLE: expected refs or stages, got '$TABLE'" ;;
esac
SHARDS=${SHARDS:-$default_shards}
read -r -a ablate_args <<<"${ABLATE_ARGS:-}"

stage=${LIPBENCH_SLURM_STAGE:-submit}
case "$stage" in
  ablate)
    exec "$LIPBENCH" ablate "$TABLE" --model "$MODEL" --data "$DATA" --subject "$SUBJECT" --seed "$SEED" \
      "${ablate_args[@]}" --shard "${LIPBENCH_SHARD:-auto}" --out "$OUT" --quiet
    ;;
  ablate-merge)
    shopt -s nullglob
    shards=("$OUT"/ablation.shard-*.json)
    ((${#shards[@]})) || die "$OUT: no shard results (ablation.shard-*.json)"
    base=${table_file%.json}
    exec "$LIPBENCH" merge "${shards[@]}" --json "$OUT/$table_file" --markdown "$OUT/$base.md" --csv "$OUT/$base.csv" \
      --latex "$OUT/$base.tex"
    ;;
  submit) ;;
  *) die "LIPBENCH_SLURM_STAGE: unknown stage '$stage'" ;;
esac

# ---- submit (on the login node) ----
for v in MODEL DATA SUBJECT OUT; do
  [[ -n ${!v:-} ]] || die "$v: not set"
done
[[ $SHARDS =~ ^[1-9][0-9]*$ ]] || die "SHARDS: expected a positive number of array tasks, got '$SHARDS'"
# shellcheck source=tools/slurm/submit_common.sh
source "$(dirname "${BASH_SOURCE[0]}")/submit_common.sh"
resolve_lipbench
script=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/$(basename "${BASH_SOURCE[0]}")
# The jobs' own logs go beside the output folder's contents, in a folder ablate does not own.
logs=$OUT.slurm-logs
mkdir -p "$logs"
export LIPBENCH MODEL DATA SUBJECT SEED TABLE OUT SHARDS ABLATE_ARGS

array_job=$(submit "$script" ablate "" --array=0-$((SHARDS - 1)) --output="$logs/ablate-%A_%a.out")
merge_job=$(submit "$script" ablate-merge "$array_job" --output="$logs/ablate-merge-%j.out")
echo "ablate $TABLE: job $array_job (array 0-$((SHARDS - 1))), ablate-merge: job $merge_job -> $OUT/$table_file"
echo "jobs: $array_job $merge_job"

[[ ${WAIT:-0} == 1 ]] || exit 0
wait_for_jobs "$array_job,$merge_job" "$OUT/$table_file" "$logs"
