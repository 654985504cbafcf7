// `lipbench run`: inference with the in-house runner, any model family (docs/RUNNER.md); the job
// is pipeline/run.
#include <cstdio>

#include "cli/commands.hpp"
#include "pipeline/run.hpp"

namespace lipbench::cli {
namespace {

struct RunArgs {
  pipeline::RunRequest q;
  std::vector<std::string> configs;
  std::string shard;
  bool quiet = false;
};

}  // namespace

void add_run(CLI::App& app) {
  auto a = std::make_shared<RunArgs>();
  auto* c = app.add_subcommand("run", "Inference with the in-house runner (Imitator, FaceFormer, CodeTalker): audio → "
                                      "vertices (T, V*3) at the model's frame rate (30 fps VOCASET, 25 fps BIWI)");
  pipeline::RunRequest& q = a->q;
  c->add_option("--model", q.model,
                "Weights: a lipbench Imitator model (.safetensors), or a PyTorch checkpoint of FaceFormer, CodeTalker "
                "(stage 2) or Imitator (.pth, .pt, .pth.tar, Lightning .ckpt); the family is recognised from the tensors")
      ->required();
  c->add_option("--arch", q.arch, "Model family, overriding the recognised one: imitator, faceformer or codetalker");
  c->add_option("--dataset", q.dataset,
                "Set-up the weights were trained for, overriding the one recognised from the shapes: vocaset (30 fps) or biwi (25 fps)");
  c->add_option("--vqvae", q.vqvae, "CodeTalker: the stage-1 VQ-VAE checkpoint (default: looked for beside --model)");
  c->add_option("--config", a->configs,
                "Imitator .ckpt: the run's yaml (model.params.nn_model_cfg.params: train_subjects, sizes) and/or the "
                "wav2vec2 config.json (conv_stride, num_attention_heads); repeatable");
  c->add_option("--audio", q.audio, "Speech (wav/flac/...; mono-mixed, resampled to 16 kHz)");
  c->add_option("--template", q.templ,
                "Neutral mesh of the target subject: .npy (V,3), a mesh file (.ply/.obj), or templates.pkl with --subject");
  c->add_option("--subject", q.subject, "The subject whose template to take from a templates.pkl --template");
  c->add_option("--data", q.data, "Dataset: predict every sequence of --split (templates and audio from the dataset)");
  c->add_option("--split", q.split, "Split to predict with --data")->capture_default_str();
  c->add_option("--condition", q.condition,
                "Speaking style: index of the training subject (0-based) or a training subject's name (the model "
                "config's train_subjects, else VOCASET's, BIWI's or lipbench synth's training split). With --audio the "
                "default is 2; with --data it conditions every sequence on this one (files <id>.npy), and without it "
                "the family's official test script chooses (--condition-rule)");
  c->add_option("--condition-rule", q.condition_rule,
                "With --data and no --condition: fixed (every sequence on condition 2, Imitator's test script; <id>.npy) "
                "or seen-self-unseen-all (a training subject on itself, any other on every training subject, "
                "FaceFormer's and CodeTalker's test scripts; <id>_condition_<subject>.npy). Default: the family's own");
  c->add_option("--subject-onehot", q.onehot,
                "Style weights over the identity classes, comma-separated (e.g. 0,0,0.5,0.5,0,0,0,0); overrides --condition");
  c->add_option("--out", q.out, "Output: P.npy with --audio, a folder of <id>.npy / <id>_condition_<subject>.npy with --data")
      ->required();
  c->add_option("--threads", q.threads, "Threads (default: all cores); results are identical for any count");
  c->add_option("--shard", a->shard,
                "With --data: predict only shard K of N (K/N, 1-based) of the split's sorted sequence ids, each with "
                "every condition of the rule, into --out beside the other shards' files, with the record "
                "run.shard-KKKK-of-NNNN.json; auto: the task of a Slurm job array. `lipbench merge` joins the "
                "records into the run.json of the whole run (docs/SCALE.md)");
  c->add_flag("--force", q.force, "Replace an existing non-empty output folder (--data; with --shard: remove its run.json)");
  c->add_flag("--quiet", a->quiet, "No progress or summary");
  c->callback([a] {
    a->q.config.clear();
    for (const std::string& f : a->configs) a->q.config += (a->q.config.empty() ? "" : ",") + f;
    a->q.progress = !a->quiet;
    if (!a->shard.empty()) a->q.shard = pipeline::parse_shard(a->shard);
    a->q.command_line = g_command_line;
    const pipeline::RunSummary s = pipeline::run(a->q);
    if (!a->quiet) std::printf("%s\n", s.message.c_str());
  });
}

}  // namespace lipbench::cli
