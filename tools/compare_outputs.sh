#!/usr/bin/env bash
# Runs the same eval / run / plot / leaderboard / error cases with two lipbench binaries and compares
# every output: each file written, stdout, stderr and the exit code. The result JSONs are compared
# with their "lipbench.command" removed (it records the command line); everything else byte for byte.
#   tools/compare_outputs.sh OLD_BIN NEW_BIN [WORK_DIR]
# Prints one line per differing output, then "N files compared, M differ" (exit 1 when M > 0).
# Inputs are generated with OLD_BIN (lipbench synth --preset mini and biwi-mini, the preprocess/pack
# layouts, baseline and tiny-Imitator predictions, hand-made broken predictions) plus the committed
# fixtures of tests/fixtures and tools/models. Both binaries run under the same path (a symlink) in
# the same folder, so paths in messages agree.
set -uo pipefail
old=$(realpath "$1")
new=$(realpath "$2")
work=${3:-$(mktemp -d /tmp/compare_outputs.XXXXXX)}
root=$(cd "$(dirname "$0")/.." && pwd)
py=/usr/bin/python3
mkdir -p "$work"
work=$(realpath "$work")
in=$work/in
rm -rf "$work/bin" "$work/res" && mkdir -p "$work/bin" "$work/res" "$in"
model=$root/tools/models/imitator_tiny.safetensors

# ---- inputs (generated once, with the old binary) -------------------------------------------
if [ ! -e "$in/.done" ]; then
  rm -rf "$in" && mkdir -p "$in"
  g() { "$old" "$@" >/dev/null 2>"$in/setup.err" || { echo "setup failed: $*" >&2; cat "$in/setup.err" >&2; exit 3; }; }
  g synth --preset mini --out "$in/data" -q
  g preprocess vocaset --raw "$in/data" --out "$in/ff" -q
  g pack --data "$in/data" --out "$in/data.h5" -q
  g synth --preset biwi-mini --out "$in/biwi" -q
  for m in static mean ridge; do
    g baseline fit "$m" --data "$in/data" --out "$in/$m.safetensors" --quiet
    g baseline predict "$in/$m.safetensors" --data "$in/data" --split test --out "$in/pred_$m" --quiet
  done
  g baseline fit mean --data "$in/biwi" --split train --out "$in/biwi_mean.safetensors" --quiet
  g baseline predict "$in/biwi_mean.safetensors" --data "$in/biwi" --split test-a --out "$in/pred_biwi" --quiet
  g run --model "$model" --data "$in/data" --split test --out "$in/pred_imitator" --quiet
  g run --model "$model" --data "$in/data" --split val --out "$in/pred_imitator_val" --quiet
  # per-file run records (<file>.run.json, as `run --audio --out DIR/<id>.npy` writes them): two
  # files with the folder's record, one with a record of another style, the rest with none
  mkdir -p "$in/pred_perfile"
  cp "$in"/pred_imitator/*.npy "$in/pred_perfile/"
  set -- "$in"/pred_perfile/*.npy
  cp "$in/pred_imitator/run.json" "$1.run.json"
  cp "$in/pred_imitator/run.json" "$2.run.json"
  "$py" -c "import json,sys; r=json.load(open(sys.argv[1])); r['style']='5'; json.dump(r, open(sys.argv[2],'w'))" \
    "$in/pred_imitator/run.json" "$3.run.json" || exit 3
  # broken and converted predictions, written with numpy from the mean baseline's
  "$py" - "$in" <<'EOF' || exit 3
import sys, os, shutil, numpy as np
d = sys.argv[1]; src = os.path.join(d, "pred_mean")
files = sorted(f for f in os.listdir(src) if f.endswith(".npy"))
def variant(name, fn):
    out = os.path.join(d, name); os.makedirs(out, exist_ok=True)
    for i, f in enumerate(files):
        r = fn(i, f, np.load(os.path.join(src, f)))
        if r is not None:
            np.save(os.path.join(out, r[0]), r[1])
variant("pred_mm", lambda i, f, a: (f, a * 1000.0))
variant("pred_cm", lambda i, f, a: (f, a * 100.0))
variant("pred_f64", lambda i, f, a: (f, a.astype(np.float64)))
def nan(i, f, a):
    a = a.copy()
    if i == 0: a[1, 5] = np.nan
    return (f, a)
variant("pred_nan", nan)
def inf(i, f, a):
    a = a.copy()
    if i == len(files) - 1: a[-1, 0] = np.inf
    return (f, a)
variant("pred_inf", inf)
variant("pred_wrongv", lambda i, f, a: (f, a[:, :-3]))
variant("pred_short", lambda i, f, a: (f, a[: max(1, a.shape[0] // 3)]))
variant("pred_cond", lambda i, f, a: (f.replace(".npy", "_condition_A.npy"), a))
variant("pred_cond2", lambda i, f, a: (f.replace(".npy", "_condition_B.npy"), a + 1e-4))
for f in os.listdir(os.path.join(d, "pred_cond2")):
    shutil.copy(os.path.join(d, "pred_cond2", f), os.path.join(d, "pred_cond", f))
shutil.rmtree(os.path.join(d, "pred_cond2"))
def samples(i, f, a):
    return None
out = os.path.join(d, "pred_samples"); os.makedirs(out, exist_ok=True)
rng = np.random.default_rng(0)
for f in files:
    a = np.load(os.path.join(src, f))
    for k in range(10):
        np.save(os.path.join(out, f.replace(".npy", "_sample_%d.npy" % k)), a + rng.normal(0, 1e-3, a.shape).astype(a.dtype))
variant("pred_partial", lambda i, f, a: (f, a) if i else None)
variant("pred_offsets", lambda i, f, a: (f, a - a[0:1]))
out = os.path.join(d, "pred_garbage"); os.makedirs(out, exist_ok=True)
open(os.path.join(out, files[0]), "wb").write(b"not an npy file at all")
out = os.path.join(d, "pred_truncated"); os.makedirs(out, exist_ok=True)
raw = open(os.path.join(src, files[0]), "rb").read()
open(os.path.join(out, files[0]), "wb").write(raw[: len(raw) // 2])
out = os.path.join(d, "pred_unmatched"); os.makedirs(out, exist_ok=True)
shutil.copy(os.path.join(src, files[0]), os.path.join(out, files[0]))
shutil.copy(os.path.join(src, files[0]), os.path.join(out, "Nobody_000000_TA_sentence99.npy"))
os.makedirs(os.path.join(d, "pred_empty"), exist_ok=True)
open(os.path.join(d, "regions_bad.json"), "w").write('{"lips": [1, 2, 99999999]}')
open(os.path.join(d, "not_json.json"), "w").write("{")
EOF
  touch "$in/.done"
fi
seq=$("$py" -c "import os,sys; print(sorted(os.listdir(sys.argv[1]))[0][:-4])" "$in/pred_mean")
subject=${seq%_sentence*}
ff=$root/tests/fixtures/faceformer
ct=$root/tests/fixtures/codetalker

# ---- the cases --------------------------------------------------------------------------------
# c NAME ARGS...: run `lipbench ARGS` with each binary in $work/run (cleared first; @O@ is that
# folder) and keep stdout, stderr, the exit code and every file written under res/NAME/{old,new}.
names=()
c() {
  local name=$1; shift
  names+=("$name")
  for which in old new; do
    local bin=$old; [ $which = new ] && bin=$new
    ln -sfn "$bin" "$work/bin/lipbench"
    rm -rf "$work/run" && mkdir -p "$work/run"
    local args=()
    for a in "$@"; do args+=("${a//@O@/$work/run}"); done
    (cd "$work/run" && "$work/bin/lipbench" "${args[@]}" >"$work/run/.stdout" 2>"$work/run/.stderr"; echo $? >"$work/run/.rc")
    mkdir -p "$work/res/$name" && mv "$work/run" "$work/res/$name/$which"
  done
}

P="--pred $in/pred_mean"
# eval: formats, layouts, options
c eval_default eval --data "$in/data" $P --json @O@/r.json --csv @O@/r.csv --markdown @O@/r.md
c eval_split eval --data "$in/data" $P --split test --json @O@/r.json
c eval_ff eval --data "$in/ff" $P --json @O@/r.json
c eval_h5 eval --data "$in/data.h5" $P --json @O@/r.json
c eval_static eval --data "$in/data" --pred "$in/pred_static" --json @O@/r.json
c eval_ridge eval --data "$in/data" --pred "$in/pred_ridge" --json -
c eval_imitator eval --data "$in/data" --pred "$in/pred_imitator" --split test --json @O@/r.json
c eval_imitator_val eval --data "$in/data" --pred "$in/pred_imitator_val" --split val --json @O@/r.json
c eval_perfile eval --data "$in/data" --pred "$in/pred_perfile" --split test --json @O@/r.json
c eval_perfile_slash eval --data "$in/data" --pred "$in/pred_perfile/" --split test --json @O@/r.json
c eval_threads1 eval --data "$in/data" $P --threads 1 --json @O@/r.json
c eval_metrics eval --data "$in/data" $P --metrics lve_codetalker,fdd_codetalker,mve --json @O@/r.json
c eval_lippair eval --data "$in/data" $P --lip-pair 10,20 --json @O@/r.json
c eval_mm eval --data "$in/data" --pred "$in/pred_mm" --pred-units mm --json @O@/r.json
c eval_cm eval --data "$in/data" --pred "$in/pred_cm" --pred-units cm --json @O@/r.json
c eval_f64 eval --data "$in/data" --pred "$in/pred_f64" --json @O@/r.json
c eval_nochecks eval --data "$in/data" --pred "$in/pred_mm" --no-sanity-checks --json @O@/r.json
c eval_cond_all eval --data "$in/data" --pred "$in/pred_cond" --condition all --json @O@/r.json
c eval_cond_a eval --data "$in/data" --pred "$in/pred_cond" --condition A --json @O@/r.json
c eval_samples eval --data "$in/data" --pred "$in/pred_samples" --json @O@/r.json
c eval_sample3 eval --data "$in/data" --pred "$in/pred_samples" --sample 3 --json @O@/r.json
c eval_sample_metrics eval --data "$in/data" --pred "$in/pred_samples" --sample-metrics diversity_facediffuser,diversity_probtalk3d,mee_probtalk3d,ce_probtalk3d --json @O@/r.json
c eval_partial eval --data "$in/data" --pred "$in/pred_partial" --split test --json @O@/r.json
c eval_offsets eval --data "$in/data" --pred "$in/pred_offsets" --pred-offsets --no-sanity-checks --json @O@/r.json
c eval_proto_imitator eval --data "$in/data" $P --protocol imitator-vocaset --as-printed --json @O@/r.json
c eval_proto_ct eval --data "$in/data" $P --protocol codetalker-vocaset --json @O@/r.json
c eval_proto_fd eval --data "$in/data" $P --protocol facediffuser --json @O@/r.json
c eval_proto_force eval --data "$in/data" $P --protocol codetalker-biwi --protocol-force --json @O@/r.json
c eval_biwi eval --data "$in/biwi" --pred "$in/pred_biwi" --split test-a --json @O@/r.json
c eval_biwi_ct eval --data "$in/biwi" --pred "$in/pred_biwi" --split test-a --protocol codetalker-biwi --json @O@/r.json
c eval_quiet eval --data "$in/data" $P --quiet --json @O@/r.json
c eval_region eval --data "$in/data" $P --upper-face forehead --json @O@/r.json
# other commands
c run_audio run --model "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --out @O@/p.npy
c run_audio_c5 run --model "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --condition 5 --out @O@/p.npy
c run_data run --model "$model" --data "$in/data" --split val --out @O@/pred --threads 1 --quiet
c plot_ld plot lip-distance --data "$in/data" $P --sequence "$seq" --out @O@/ld.svg --csv @O@/ld.csv
c plot_ld_dtw plot lip-distance --data "$in/data" $P --pred "$in/pred_ridge" --names mean,ridge --sequence "$seq" --out @O@/ld.svg --csv @O@/ld.csv --dtw
c compare_same compare "$in/../res/eval_default/old/r.json" "$in/../res/eval_default/old/r.json"
c compare_tol compare "$in/../res/eval_default/old/r.json" "$in/../res/eval_static/old/r.json" --tolerance 1%
c inspect_pred inspect "$in/pred_mean"
c inspect_data inspect "$in/data" --json
c leaderboard leaderboard --data "$in/data" --split test --methods static,mean --out @O@/lb --quiet
# errors
c e_nopred eval --data "$in/data" --pred "$in/nope"
c e_nodata eval --data "$in/nope" $P
c e_empty eval --data "$in/data" --pred "$in/pred_empty"
c e_nan eval --data "$in/data" --pred "$in/pred_nan" --json @O@/r.json
c e_inf eval --data "$in/data" --pred "$in/pred_inf" --json @O@/r.json
c e_wrongv eval --data "$in/data" --pred "$in/pred_wrongv"
c e_short eval --data "$in/data" --pred "$in/pred_short"
c e_mm eval --data "$in/data" --pred "$in/pred_mm"
c e_units eval --data "$in/data" $P --pred-units km
c e_resample eval --data "$in/data" $P --pred-resample cubic
c e_garbage eval --data "$in/data" --pred "$in/pred_garbage"
c e_truncated eval --data "$in/data" --pred "$in/pred_truncated"
c e_cond eval --data "$in/data" --pred "$in/pred_cond"
c e_cond_missing eval --data "$in/data" --pred "$in/pred_cond" --condition Z
c e_complete eval --data "$in/data" --pred "$in/pred_partial" --split test --require-complete
c e_complete_nosplit eval --data "$in/data" $P --require-complete
c e_unmatched eval --data "$in/data" --pred "$in/pred_unmatched" --split test --require-complete
c e_split eval --data "$in/data" $P --split nosuch
c e_metrics eval --data "$in/data" $P --metrics lve,nosuch
c e_metrics_empty eval --data "$in/data" $P --metrics ,
c e_lippair eval --data "$in/data" $P --lip-pair 1
c e_lippair_range eval --data "$in/data" $P --lip-pair 1,99999999
c e_regions eval --data "$in/data" $P --regions "$in/regions_bad.json"
c e_regions_json eval --data "$in/data" $P --regions "$in/not_json.json"
c e_region_flag eval --data "$in/data" $P --region lips
c e_region_twice eval --data "$in/data" $P --region lips=a.txt,lips=b.txt
c e_proto eval --data "$in/data" $P --protocol nosuch
c e_proto_metrics eval --data "$in/data" $P --protocol imitator-vocaset --metrics mve
c e_proto_biwi eval --data "$in/data" $P --protocol codetalker-biwi
c e_force eval --data "$in/data" $P --protocol-force
c e_asprinted eval --data "$in/data" $P --as-printed
c e_sample_neg eval --data "$in/data" --pred "$in/pred_samples" --sample -3
c e_samplemetric eval --data "$in/data" --pred "$in/pred_samples" --sample-metrics nosuch
c e_samplemetric_sample eval --data "$in/data" --pred "$in/pred_samples" --sample-metrics diversity_facediffuser --sample 1
c e_samplemetric_one eval --data "$in/data" $P --sample-metrics diversity_facediffuser
c e_samplenaming eval --data "$in/data" --pred "$in/pred_samples" --sample-naming x
c e_sample_none eval --data "$in/data" $P --sample 2
c e_json_dir eval --data "$in/data" $P --json "$in/pred_mean"
c e_fps eval --data "$in/data" $P --pred-fps 60
c e_missing_flag eval --data "$in/data"
c e_unknown_flag eval --data "$in/data" $P --bogus
c e_run_cond run --model "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --condition 99 --out @O@/p.npy
c e_run_condname run --model "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --condition Nobody --out @O@/p.npy
c e_run_rule run --model "$model" --data "$in/data" --condition-rule nosuch --out @O@/pred
c e_run_rule_audio run --model "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --condition-rule fixed --out @O@/p.npy
c e_run_onehot run --model "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --subject-onehot 1,2 --out @O@/p.npy
c e_run_onehot_nan run --model "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --subject-onehot 1,x,0,0 --out @O@/p.npy
c e_run_arch run --model "$model" --arch nosuch --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --out @O@/p.npy
c e_run_dataset run --model "$model" --dataset nosuch --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --out @O@/p.npy
c e_run_dataset_biwi run --model "$model" --dataset biwi --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --out @O@/p.npy
c e_run_vqvae run --model "$model" --vqvae "$model" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --out @O@/p.npy
c e_run_config run --model "$model" --config "$in/not_json.json" --audio "$ff/audio_1s.wav" --template "$ff/template_vocaset.npy" --out @O@/p.npy
c e_run_mixed run --model "$model" --data "$in/data" --audio "$ff/audio_1s.wav" --out @O@/pred
c e_run_ct_cond run --model "$ct/vocaset_stage2.pth.tar" --audio "$ff/audio_1s.wav" --template "$ct/template_vocaset.npy" --condition 99 --out @O@/p.npy
c e_plot_seq plot lip-distance --data "$in/data" $P --sequence nosuch --out @O@/ld.svg
c e_plot_names plot lip-distance --data "$in/data" $P --names a,b --sequence "$seq" --out @O@/ld.svg
c e_plot_fps plot lip-distance --data "$in/data" $P --data-fps -1 --sequence "$seq" --out @O@/ld.svg
c e_plot_offsets plot lip-distance --pred "$in/pred_mean/$seq.npy" --pred-offsets --out @O@/ld.svg
c e_plot_heat_subject plot heatmap --data "$in/data" $P --subject Nobody --out @O@/h.png
c e_compare_tol compare "$in/../res/eval_default/old/r.json" "$in/../res/eval_default/old/r.json" --tolerance x
c e_compare_tol_metric compare "$in/../res/eval_default/old/r.json" "$in/../res/eval_default/old/r.json" --tolerance nosuch=1%
c e_lb_methods leaderboard --data "$in/data" --split test --methods "" --out @O@/lb
c e_lb_models leaderboard --data "$in/data" --split test --methods mean --models mean="$model" --out @O@/lb
c e_lb_split leaderboard --data "$in/data" --split nosuch --methods mean --out @O@/lb
c e_baseline_lambdas baseline fit ridge --data "$in/data" --lambdas=-1 --out @O@/m.safetensors
c e_baseline_context baseline fit ridge --data "$in/data" --context 99 --out @O@/m.safetensors
c e_baseline_split baseline predict "$in/mean.safetensors" --data "$in/data" --split nosuch --out @O@/p
c e_synth_preset synth --preset nosuch --out @O@/s
c e_report_layout report --results "$in/../res/eval_default/old/r.json" --layout nosuch --out @O@/rep
c e_report_none report --results "$in/nope.json" --out @O@/rep
c e_adapt_stages adapt --model "$model" --data "$in/data" --subject "$subject" --stages style,nosuch --out @O@/a.safetensors
c e_adapt_epochs adapt --model "$model" --data "$in/data" --subject "$subject" --epochs 1,2,3 --out @O@/a.safetensors
c e_adapt_lr adapt --model "$model" --data "$in/data" --subject "$subject" --lr -1 --out @O@/a.safetensors
c e_adapt_order adapt --model "$model" --data "$in/data" --subject "$subject" --order x --out @O@/a.safetensors
c e_adapt_protocol adapt --model "$model" --data "$in/data" --subject "$subject" --protocol x --out @O@/a.safetensors
c e_adapt_refs adapt --model "$model" --data "$in/data" --subject "$subject" --refs 2 --ref-sentences a --out @O@/a.safetensors
c e_adapt_val adapt --model "$model" --data "$in/data" --subject "$subject" --refs 2 --val-sentences nosuch --out @O@/a.safetensors
c e_adapt_dropout adapt --model "$model" --data "$in/data" --subject "$subject" --cache-dropout 2 --out @O@/a.safetensors
c e_ablate_seq ablate refs --model "$model" --data "$in/data" --subject "$subject" --refs 1 --sequence nosuch --out @O@/ab
c e_ablate_split ablate refs --model "$model" --data "$in/data" --subject "$subject" --refs 1 --test-split nosuch --out @O@/ab

# ---- compare ----------------------------------------------------------------------------------
"$py" - "$work/res" "${names[@]}" <<'EOF'
import sys, os, json
res = sys.argv[1]; names = sys.argv[2:]
compared = differ = errors = 0
def load(p):
    with open(p, "rb") as f: return f.read()
def strip(b):
    try: j = json.loads(b)
    except Exception: return b
    if isinstance(j, dict) and isinstance(j.get("lipbench"), dict): j["lipbench"].pop("command", None)
    return json.dumps(j, sort_keys=True).encode()
for n in names:
    o, w = os.path.join(res, n, "old"), os.path.join(res, n, "new")
    if load(os.path.join(o, ".rc")).strip() != b"0": errors += 1
    files = set()
    for base in (o, w):
        for dp, _, fs in os.walk(base):
            for f in fs: files.add(os.path.relpath(os.path.join(dp, f), base))
    for f in sorted(files):
        compared += 1
        po, pw = os.path.join(o, f), os.path.join(w, f)
        if not (os.path.exists(po) and os.path.exists(pw)):
            differ += 1; print("differ: %s/%s (only in %s)" % (n, f, "old" if os.path.exists(po) else "new")); continue
        a, b = load(po), load(pw)
        if a != b and (not f.endswith(".json") and f != ".stdout" or strip(a) != strip(b)):
            differ += 1; print("differ: %s/%s" % (n, f))
print("%d cases (%d exit non-zero), %d files compared, %d differ" % (len(names), errors, compared, differ))
sys.exit(1 if differ else 0)
EOF
