#!/usr/bin/env bash
# Two lipbench binaries on the same `lipbench run` inputs: their predictions (P.npy, cmp) and run
# records (P.npy.run.json, all but the command line) must be byte-identical, for each family and
# each kind of weights file: Imitator's committed tiny model (safetensors), the Lightning .ckpt
# fixture with --config (build/fixtures/imitator/ckpt, written by ctest's fixture step),
# FaceFormer BIWI and CodeTalker vocaset (committed fixtures), and - when bench/run_bench.sh has
# made it - the full-size Imitator at conditions 0 and 2. Then each binary's whole process on the
# full-size model at 4 s of audio (hash cached, and LIPBENCH_HASH_CACHE=0), alternating, with the
# load average before and after and user+sys CPU beside the wall time.
#   bench/run_record_compare.sh OLD_BIN NEW_BIN [RUNS]      (exit 1 when an output differs)
set -u
old=$1 new=$2 runs=${3:-3}
root=$(cd "$(dirname "$0")/.." && pwd)
py=/usr/bin/python3
work=$(mktemp -d /tmp/lipbench-record-compare.XXXXXX)
trap 'rm -rf "$work"' EXIT
bench=${LIPBENCH_BENCH_DIR:-/tmp/lipbench-run-bench}
ck=$root/build/fixtures/imitator/ckpt ff=$root/tests/fixtures/faceformer ct=$root/tests/fixtures/codetalker
$py -c "import numpy as np; np.save('$work/t1000.npy', np.zeros((1000, 3), np.float32))"
declare -A cases=(
  [imitator-safetensors]="--model $root/tools/models/imitator_tiny.safetensors --audio $ct/audio_1s.wav --template $work/t1000.npy"
  [imitator-ckpt]="--model $ck/model.ckpt --config $ck/config.yaml --config $ck/wav2vec_config.json --audio $ck/audio.wav --template $ck/template.npy"
  [faceformer-biwi]="--model $ff/biwi.pth --audio $ff/audio_1s.wav --template $ff/template_biwi.npy --condition 3"
  [codetalker-vocaset]="--model $ct/vocaset_stage2.pth.tar --audio $ct/audio_1s.wav --template $ct/template_vocaset.npy"
)
if [[ -f $bench/full.safetensors ]]; then
  for c in 0 2; do
    cases[imitator-full-c$c]="--model $bench/full.safetensors --audio $bench/a4.wav --template $bench/template.npy --condition $c --threads 2"
  done
fi
status=0
for k in $(printf '%s\n' "${!cases[@]}" | sort); do
  for b in old new; do
    bin=$old; [[ $b == new ]] && bin=$new
    # shellcheck disable=SC2086
    "$bin" run ${cases[$k]} --quiet --out "$work/$k.$b.npy" || { echo "$k: $b failed"; status=1; continue 2; }
    $py -c "import json, sys; j = json.load(open(sys.argv[1])); j['lipbench']['command'] = ''; open(sys.argv[2], 'w').write(json.dumps(j, indent=2))" \
      "$work/$k.$b.npy.run.json" "$work/$k.$b.json"
  done
  if cmp -s "$work/$k.old.npy" "$work/$k.new.npy" && cmp -s "$work/$k.old.json" "$work/$k.new.json"; then
    echo "$k: P.npy and run.json (but the command) identical"
  else
    echo "$k: DIFFERENT"; diff "$work/$k.old.json" "$work/$k.new.json"; status=1
  fi
done
if [[ -f $bench/full.safetensors ]]; then
  echo "whole process, full-size Imitator, 4 s of audio, 2 threads: $(uptime)"
  for mode in cached uncached; do
    for _ in $(seq "$runs"); do
      for b in old new; do
        bin=$old; [[ $b == new ]] && bin=$new
        env=(); [[ $mode == uncached ]] && env=(LIPBENCH_HASH_CACHE=0)
        /usr/bin/time -f "$mode $b: wall %e s, user %U s, sys %S s" env "${env[@]}" "$bin" run --model "$bench/full.safetensors" \
          --audio "$bench/a4.wav" --template "$bench/template.npy" --threads 2 --quiet --out "$work/t.npy"
      done
    done
  done 2>&1
  echo "after: $(uptime)"
fi
exit $status
