#!/usr/bin/env bash
# The main job, run by `./run.sh demo`: the embedded default dataset → baselines → eval → report.
#   tools/demo.sh LIPBENCH_BINARY OUT_DIR
# Writes OUT_DIR/report.html, report.md, metrics.json, the lip-distance plots (PNG), a heat map and
# a side-by-side video with the sentence's audio (video_ridge.mp4, or .avi without an MPEG-4 encoder) and, under
# OUT_DIR/leaderboard, each method's result JSON and the leaderboard table. Runs without a display
# (lipbench starts its own Xvfb for the plots).
set -euo pipefail
bin=$1
out=$2
root=$(cd "$(dirname "$0")/.." && pwd)
model=$root/tools/models/imitator_tiny.safetensors
mkdir -p "$out"
start=$(date +%s)
say() { echo "demo: $*"; }

say "$("$bin" --version)"
say "1/8 synthetic dataset (lipbench synth --preset mini) → $out/data"
"$bin" synth --preset mini --out "$out/data" --force -q
say "2/8 FaceFormer layout (lipbench preprocess vocaset) → $out/faceformer"
"$bin" preprocess vocaset --raw "$out/data" --out "$out/faceformer" --force -q
say "3/8 HDF5 store (lipbench pack) → $out/data.h5"
"$bin" pack --data "$out/data" --out "$out/data.h5" --force -q
say "4/8 the in-house Imitator runner with the committed tiny model (lipbench run)"
"$bin" run --model "$model" --data "$out/data" --split test --out "$out/imitator_tiny" --force --quiet
say "5/8 baselines fitted on train; they and the tiny Imitator, FaceFormer and CodeTalker ranked on test (lipbench leaderboard --models)"
# faceformer_tiny.pth and codetalker_tiny_stage2.pth.tar (its VQ-VAE codetalker_tiny_stage1.pth.tar beside it):
# the two families (vocaset set-up) trained on the mini train split and saved in their official checkpoint
# formats (tools/models/README.md); lipbench runs them with their official test rule: the unseen test
# subject is conditioned on each of the 4 training subjects, each sequence-condition pair one item.
"$bin" leaderboard --data "$out/data" --split test --methods "static,mean,ridge,retrieval,$out/imitator_tiny" \
  --models "faceformer=$root/tools/models/faceformer_tiny.pth,codetalker=$root/tools/models/codetalker_tiny_stage2.pth.tar" \
  --out "$out/leaderboard" --quiet
cat "$out/leaderboard/leaderboard.md"
# the report: every method; FaceFormer and CodeTalker (scored over the 4 conditions) are drawn with their first
results=()
for m in static mean ridge retrieval imitator_tiny faceformer codetalker; do results+=("$out/leaderboard/$m.json"); done
seq=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['sequences'][0]['id'])" "${results[0]}")
subject=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['sequences'][0]['subject'])" "${results[0]}")
say "6/8 style adaptation with the seed's settings and the official protocol (lipbench ablate stages, ablate refs)"
# Adam lr 1e-4 for both stages, up to 300 + 300 epochs, --protocol official (all defaults).
"$bin" ablate stages --model "$model" --data "$out/data" --subject "$subject" --refs 4 \
  --out "$out/ablation_stages" --force --quiet >/dev/null
"$bin" ablate refs --model "$model" --data "$out/data" --subject "$subject" --refs 1,4,10,20 \
  --out "$out/ablation_refs" --force --quiet >/dev/null
"$bin" report --results "$out"/ablation_stages/results/stage_{initial,style,basis}.json --layout ablation-stages \
  --out "$out/ablation" --title "lipbench demo: adaptation stages (seed Table 2 protocol)" >/dev/null
say "Table 2 (adaptation stages, 4 references):"
cat "$out/ablation_stages/table2.md"
say "Table 1 (number of reference sequences):"
cat "$out/ablation_refs/table1.md"
say "7/8 plots and report"
for m in static mean ridge retrieval imitator_tiny; do
  pred=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['pred']['path'])" "$out/leaderboard/$m.json")
  "$bin" plot lip-distance --data "$out/data" --pred "$pred" --names "$m" --sequence "$seq" \
    --out "$out/lip_distance_${m}.png"
done
ridge=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['pred']['path'])" "$out/leaderboard/ridge.json")
"$bin" plot heatmap --data "$out/data" --pred "$ridge" --subject "$subject" --out "$out/heatmap_ridge.png"
# the video: ground truth | prediction | error, the lip-distance strip, the sentence's audio (H.264 + AAC)
"$bin" plot video --data "$out/data" --pred "$ridge" --names ridge --sequence "$seq" --out "$out/video_ridge.mp4"
"$bin" report --results "${results[@]}" --out "$out" --title "lipbench demo: baselines and the tiny Imitator, FaceFormer and CodeTalker on the synthetic mini set" --data "$out/data" --plots 0  # --data: the interactive viewer
say "8/8 BIWI's processed layout (synth --preset biwi-mini: V = 23370, 25 fps), baselines on CodeTalker's Test-A"
"$bin" synth --preset biwi-mini --out "$out/biwi" --force -q
"$bin" leaderboard --data "$out/biwi" --split test-a --methods static,mean,ridge,retrieval \
  --out "$out/biwi_leaderboard" --quiet
cat "$out/biwi_leaderboard/leaderboard.md"
say "the same with CodeTalker's protocol (--protocol codetalker-biwi: LVE pooled over frames, FDD; synthetic regions, so not comparable with its tables)"
"$bin" leaderboard --data "$out/biwi" --split test-a --methods static,mean,ridge,retrieval --protocol codetalker-biwi \
  --out "$out/biwi_codetalker" --quiet
cat "$out/biwi_codetalker/leaderboard.md"
# the video's audio track, checked without ffprobe: the AAC sample entry ('mp4a') of the mp4's track table
if [[ -f "$out/video_ridge.mp4" ]] && LC_ALL=C grep -q mp4a "$out/video_ridge.mp4"; then
  say "video_ridge.mp4 has an audio track (AAC)"
else
  say "warning: video_ridge.mp4 has no audio track"
fi
say "3D MEAD's FLAME parameters (synth --preset mead-mini, with a synthetic FLAME model): eval by emotion and intensity"
"$bin" synth --preset mead-mini --out "$out/mead" --force -q
# A "method" that under-articulates: the ground truth's expression and jaw parameters × 0.7, turned
# into vertices by numpy (tools/mead_to_vertices.py, ProbTalk3D's param_to_vert.py conversion).
test_ids=$(cd "$out/mead/param" && ls M003_* W009_* | sed 's/\.npy$//' | paste -sd, -)
/usr/bin/python3 "$root/tools/mead_to_vertices.py" --data "$out/mead" --flame-model "$out/mead/generic_model.npz" \
  --out "$out/mead_pred" --expression-scale 0.7 --jaw-scale 0.7 --ids "$test_ids"
"$bin" eval --data "$out/mead" --pred "$out/mead_pred" --flame-model "$out/mead/generic_model.npz" --split test \
  --metrics lip_max,lve_codetalker,fdd_codetalker,mve --json "$out/mead_eval.json" 2>/dev/null
say "done in $(( $(date +%s) - start )) s"
say "report: $out/report.html (also report.md, metrics.json, lip_distance_*.png, heatmap_ridge.png, video_ridge.mp4)"
say "BIWI: $out/biwi_leaderboard/leaderboard.md"
say "3D MEAD: $out/mead_eval.json (its breakdown: per emotion and per intensity)"
say "adaptation: $out/ablation_stages/table2.md, figure2.png; $out/ablation_refs/table1.md, figure1.png; report $out/ablation/report.html"
