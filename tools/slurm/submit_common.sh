# Sourced by tools/slurm/run_eval.sh and ablate.sh on the login node (their "submit" part; the jobs
# themselves run the calling script only: sbatch copies it to the node's spool, without this file).
# The caller defines die() and sets LIPBENCH and SBATCH_ARGS.

# LIPBENCH as an absolute path the nodes can run; sbatch on PATH.
resolve_lipbench() {
  command -v sbatch >/dev/null || die "sbatch: not found (is this a Slurm login node?)"
  command -v "$LIPBENCH" >/dev/null || die "LIPBENCH: '$LIPBENCH' is not an executable"
  LIPBENCH=$(command -v "$LIPBENCH")
  [[ $LIPBENCH == /* ]] || LIPBENCH=$(pwd)/$LIPBENCH
  read -r -a sbatch_args <<<"${SBATCH_ARGS:-}"
}

# submit SCRIPT STAGE DEPENDENCY [sbatch flags...]: submits SCRIPT with LIPBENCH_SLURM_STAGE=STAGE
# (after job DEPENDENCY when given) and prints the job id.
submit() {
  local script=$1 s=$2 dep=$3
  shift 3
  local flags=(--parsable --export=ALL,LIPBENCH_SLURM_STAGE="$s" --job-name="lipbench-$s" "$@" "${sbatch_args[@]}")
  [[ -n $dep ]] && flags+=(--dependency=afterok:"$dep" --kill-on-invalid-dep=yes)
  local id
  id=$(sbatch "${flags[@]}" "$script") || die "sbatch of the $s job failed"
  echo "${id%%;*}"  # "id;cluster" on a multi-cluster set-up
}

# wait_for_jobs IDS FILE LOGS: with WAIT=1, waits until the jobs IDS (comma-separated) have left
# the queue (at most WAIT_TIMEOUT seconds, default 86400) and dies unless they wrote FILE.
wait_for_jobs() {
  local ids=$1 file=$2 logs=$3 start=$SECONDS
  while squeue -h -j "$ids" -o %i 2>/dev/null | grep -q .; do
    ((SECONDS - start < ${WAIT_TIMEOUT:-86400})) || die "the jobs $ids are still queued after ${WAIT_TIMEOUT:-86400} s"
    sleep 2
  done
  [[ -f $file ]] || die "the jobs ended without writing $file (the logs: $logs)"
  echo "wrote $file"
}
