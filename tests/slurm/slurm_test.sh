#!/usr/bin/env bash
# The Slurm tests (ctest label `slurm`, tests/CMakeLists.txt; docs/SCALE.md "Slurm"): each starts a
# real single-node Slurm on localhost (start_slurm.sh), submits lipbench jobs to it and checks what
# they wrote against the same job run here without Slurm, on the synthetic `mini` set and the tiny
# Imitator of tools/models/.
#
#   tests/slurm/slurm_test.sh cluster  LIPBENCH   a job array of plain (unsharded) `lipbench eval`s,
#                                                 each equal to the local one; the task variables
#                                                 each task saw; a job held by --dependency=afterok
#   tests/slurm/slurm_test.sh eval     LIPBENCH   tools/slurm/run_eval.sh with PRED (eval only), 3 shards:
#                                                 the merged eval.json equals the unsharded one but
#                                                 for lipbench.command
#   tests/slurm/slurm_test.sh run_eval LIPBENCH   tools/slurm/run_eval.sh with 3 shards: the merged
#                                                 eval.json and run.json equal the unsharded ones but
#                                                 for lipbench.command, every .npy byte-identical
#   tests/slurm/slurm_test.sh ablate   LIPBENCH   tools/slurm/ablate.sh (ablate refs, 2 shards): the
#                                                 merged Table 1 files equal the unsharded ones but for
#                                                 the command, every .npy byte-identical
# Exit 77 (ctest's SKIP_RETURN_CODE) when Slurm is not installed.
set -euo pipefail
mode=$1
lipbench=$(realpath "$2")
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
py=/usr/bin/python3
model=$root/tools/models/imitator_tiny.safetensors

# shellcheck source=start_slurm.sh
source "$here/start_slurm.sh"
slurm_start
work=$SLURM_TEST_DIR/work
mkdir -p "$work"
cd "$work"

fail() {
  echo "slurm_test: FAILED: $*" >&2
  exit 1
}

# The inputs and the unsharded reference, here, without Slurm.
timeout 120 "$lipbench" synth --preset mini --out MINI -q
timeout 120 "$lipbench" run --model "$model" --data MINI --split test --out ref_pred --quiet
timeout 120 "$lipbench" eval --data "$work/MINI" --pred "$work/ref_pred" --split test --json ref_eval.json >/dev/null

case "$mode" in
  cluster)
    # shellcheck disable=SC2016  # expanded by the job
    array=$(sbatch --parsable --array=0-2 --output="$work/task-%a.out" --wrap \
      'echo "task $SLURM_ARRAY_TASK_ID of $SLURM_ARRAY_TASK_COUNT from $SLURM_ARRAY_TASK_MIN" > '"$work"'/task-$SLURM_ARRAY_TASK_ID.env
       exec '"$lipbench"' eval --data '"$work"'/MINI --pred '"$work"'/ref_pred --split test --json '"$work"'/eval-$SLURM_ARRAY_TASK_ID.json')
    after=$(sbatch --parsable --dependency=afterok:"$array" --output="$work/after.out" --wrap \
      "ls $work/eval-0.json $work/eval-1.json $work/eval-2.json > $work/after.txt")
    slurm_wait_jobs 240 "$array" "$after"
    for k in 0 1 2; do
      [[ $(cat "task-$k.env") == "task $k of 3 from 0" ]] || fail "task $k saw: $(cat "task-$k.env")"
      $py "$here/same_result.py" ref_eval.json "eval-$k.json" || fail "the job's eval-$k.json differs from the local one"
    done
    [[ $(wc -l <after.txt) == 3 ]] || fail "the afterok job did not see the three results: $(cat after.txt)"
    echo "slurm_test cluster: 3 array tasks and 1 dependent job completed; each eval equals the local one"
    ;;
  eval)
    LIPBENCH=$lipbench DATA=$work/MINI SPLIT=test PRED=$work/ref_pred OUT=$work/out SHARDS=3 \
      timeout 60 "$root/tools/slurm/run_eval.sh" | tee submit.txt
    read -r -a jobs <<<"$(sed -n 's/^jobs: //p' submit.txt)"
    ((${#jobs[@]} == 2)) || fail "run_eval.sh printed no two job ids"
    slurm_wait_jobs 300 "${jobs[@]}"
    ls out/eval/eval.shard-000{1,2,3}-of-0003.json >/dev/null || fail "the three shard results are not in out/eval"
    for k in 1 2 3; do
      n=$($py -c 'import json, sys; print(len(json.load(open(sys.argv[1]))["sequences"]))' "out/eval/eval.shard-000$k-of-0003.json")
      ((n == 2)) || fail "shard $k/3 scored $n sequences, expected 2 of the 6"
    done
    $py "$here/same_result.py" ref_eval.json out/eval.json || fail "the merged eval.json differs from the unsharded one"
    echo "slurm_test eval: 3 eval shards merged by the afterok job; eval.json equals the unsharded one but for the command"
    ;;
  run_eval)
    # The unsharded run + eval, written where the sharded one will write (the paths they record are
    # then the same), then moved aside.
    timeout 120 "$lipbench" run --model "$model" --data "$work/MINI" --split test --out "$work/out/pred" --quiet
    timeout 120 "$lipbench" eval --data "$work/MINI" --pred "$work/out/pred" --split test --json "$work/out/eval.json" >/dev/null
    mv out ref
    LIPBENCH=$lipbench DATA=$work/MINI SPLIT=test MODEL=$model OUT=$work/out SHARDS=3 RUN_ARGS="--quiet" \
      timeout 60 "$root/tools/slurm/run_eval.sh" | tee submit.txt
    read -r -a jobs <<<"$(sed -n 's/^jobs: //p' submit.txt)"
    ((${#jobs[@]} == 4)) || fail "run_eval.sh printed no four job ids"
    slurm_wait_jobs 480 "${jobs[@]}"
    ls out/pred/run.shard-000{1,2,3}-of-0003.json >/dev/null || fail "the three run shard records are not in out/pred"
    $py "$here/same_result.py" ref/pred/run.json out/pred/run.json || fail "the merged run.json differs from the unsharded one"
    $py "$here/same_result.py" ref/eval.json out/eval.json || fail "the merged eval.json differs from the unsharded one"
    n=0
    for f in ref/pred/*.npy; do
      cmp "$f" "out/pred/$(basename "$f")" || fail "out/pred/$(basename "$f") differs from the unsharded prediction"
      n=$((n + 1))
    done
    ((n == 6)) || fail "expected the 6 test sequences, the unsharded run wrote $n"
    extra=$(comm -13 <(cd ref/pred && ls) <(cd out/pred && ls) | grep -v '^run\.shard-' || true)
    [[ -z $extra ]] || fail "the sharded folder holds files the unsharded one does not: $extra"
    echo "slurm_test run_eval: 3 shards of run and of eval merged by afterok jobs; run.json and eval.json equal the unsharded ones but for the command, $n .npy byte-identical"
    ;;
  ablate)
    # Table 1 of the test subject with 1 and 4 references, 20 + 20 epochs (the default 300 + 300
    # would take minutes); unsharded into abl, moved aside, then 2 Slurm shards into abl.
    args=(--refs 1,4 --epochs 20,20 --threads 1)
    timeout 240 "$lipbench" ablate refs --model "$model" --data "$work/MINI" --subject SynthTalk_000006_TA --seed 1 \
      "${args[@]}" --out "$work/abl" --quiet
    mv abl abl_ref
    LIPBENCH=$lipbench MODEL=$model DATA=$work/MINI SUBJECT=SynthTalk_000006_TA SEED=1 OUT=$work/abl SHARDS=2 \
      ABLATE_ARGS="${args[*]}" timeout 60 "$root/tools/slurm/ablate.sh" | tee submit.txt
    read -r -a jobs <<<"$(sed -n 's/^jobs: //p' submit.txt)"
    ((${#jobs[@]} == 2)) || fail "ablate.sh printed no two job ids"
    slurm_wait_jobs 480 "${jobs[@]}"
    ls abl/ablation.shard-000{1,2}-of-0002.json >/dev/null || fail "the two shard results are not in abl"
    $py "$here/same_result.py" abl_ref/table1.json abl/table1.json || fail "the merged table1.json differs from the unsharded one"
    for f in table1.md table1.csv table1.tex; do
      [[ -f abl/$f ]] || fail "the merge wrote no abl/$f"
      cmp abl_ref/$f abl/$f || fail "abl/$f differs from the unsharded sweep's"
    done
    for f in abl_ref/results/*.json abl_ref/logs/*.json; do
      $py "$here/same_result.py" "$f" "abl/${f#abl_ref/}" || fail "abl/${f#abl_ref/} differs from the unsharded sweep's"
    done
    n=0
    while read -r f; do
      cmp "abl_ref/$f" "abl/$f" || fail "abl/$f differs from the unsharded prediction"
      n=$((n + 1))
    done < <(cd abl_ref && find pred -name '*.npy' | sort)
    ((n == 12)) || fail "expected 2 rows x 6 test predictions, the unsharded sweep wrote $n"
    echo "slurm_test ablate: 2 shards of ablate refs merged by an afterok job; Table 1 equals the unsharded one but for the command, $n .npy byte-identical"
    ;;
  *)
    fail "unknown mode '$mode'"
    ;;
esac
