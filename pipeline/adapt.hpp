#pragma once
/// \file adapt.hpp
/// Style adaptation from a dataset (`lipbench adapt`, and the ablations of pipeline/ablate.hpp;
/// docs/ADAPT.md): the settings, the reference sequences of a subject (viseme features from the
/// runner, ground truth aligned as the evaluation aligns), the adaptation itself and the adapted
/// model file with its log.
///
///   pipeline::AdaptRequest r;
///   r.model = "imitator.safetensors";  r.data = "data/synth";  r.subject = "S";  r.refs = 4;
///   r.out = "adapted.safetensors";
///   pipeline::AdaptOutcome o = pipeline::adapt_model(r);
///   pipeline::write_adapted_model(o, r.out);          // model + <out>.log.json, renamed together
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "io/safetensors.hpp"
#include "runner/adapt.hpp"
#include "runner/imitator.hpp"

namespace lipbench::pipeline {

/// The options of `lipbench adapt` (docs/CLI.md), one to one.
struct AdaptRequest {
  std::string model, data, subject, ref_sentences, out, features_npz;
  int refs = 0;
  uint64_t seed = 0;
  /// "official" (the official Imitator code's protocol, docs/ADAPT.md) or "lipbench" (the
  /// protocol of lipbench 0.1: eval's frame alignment, given order, last epoch, no validation).
  std::string protocol = "official";
  std::string stages = "style,basis", epochs = "300,300";
  // Empty / negative = the protocol's default (official: shuffle, best-val, every 2nd epoch,
  // patience 50, validation sentences "auto"; lipbench: given, last, none).
  std::string order, select, val_sentences;
  int val_every = 0, patience = -1;
  double cache_dropout = 0;  ///< train-mode dropout while the reference features are cached (official quirk), [0, 1)
  double lr = 1e-4, basis_lr = 0, lambda_mse = 1, lambda_vel = 10, lambda_lip = 0;
  int condition = 2;
  int threads = 0;  ///< 0 = all cores
  bool progress = true;  ///< per-stage progress bars on stderr (core/progress.hpp)
  std::string command_line;  ///< recorded in the log
};

/// Parses --stages/--epochs, fills in the protocol's defaults and checks every setting.
/// \throw InputError naming the option
runner::AdaptSettings settings_from(const AdaptRequest& a);

/// The protocol's defaults filled in: order, select, val_every, patience, val_sentences.
/// \throw OptionError("protocol", ...) for an unknown protocol
AdaptRequest with_protocol_defaults(const AdaptRequest& a);

/// The subject's validation sequences (`a` with protocol defaults). "none" (or "" under the
/// lipbench protocol) → none; a list "sentence19,sentence20" → those; "auto" → the subject's
/// sequences in the split 'adapt_val' if the data defines it, else the two highest-numbered of its
/// adaptation candidates (preprocess/references.hpp) when it has at least 3 (VOCASET: sentences 19
/// and 20, as the official configuration), else none. `source` says which rule applied.
/// \throw InputError naming --val-sentences (unknown sequence, also a reference)
std::vector<std::string> validation_ids(const AdaptRequest& a, const Dataset& d, std::string* source = nullptr);

/// The selection a run uses: "best-val" without validation sequences falls back to "last" when
/// --val-sentences is "auto" (it found none; the log records "last").
/// \throw OptionError("val_sentences", ...) when validation was asked for but none was given
void settle_selection(const AdaptRequest& a, bool have_validation, runner::AdaptSettings& s);

/// The references drawn or given by `a` (--refs / --ref-sentences), never one of `val`.
/// `selection` receives the draw's record (--refs only).
std::vector<std::string> reference_ids(const AdaptRequest& a, const Dataset& d, const std::vector<std::string>& val,
                                       nlohmann::json* selection = nullptr);

/// A loss for progress lines and summaries ("%.6g").
std::string fmt_loss(double v);

/// The reference sequences `ids` of `a.subject`: viseme features computed once per reference with
/// the runner (kept in memory), ground truth strided to the model's 30 fps (60 fps → G[::2]) and
/// both truncated to the shorter (metrics::plan_alignment, as eval aligns); offsets = vertices −
/// the subject's template.
/// \throw InputError (no template, vertex count mismatch, no audio, < 2 frames, fps not a multiple)
///
/// Under the official protocol (`a` with protocol defaults) the features are instead interpolated
/// to exactly the ground truth's frame count at 30 fps (nn_model.style_forward's frame_num), no
/// truncation; a length that differs by more than max(3, 10 %) from the audio's is refused.
/// `style` is the decoder's token 0 for first_token "style" models (default: the start
/// condition's); `dropout` > 0 computes the features with train-mode dropout (--cache-dropout),
/// seeded per sequence from a.seed, `stage` and the id.
std::vector<runner::AdaptSequence> dataset_references(const AdaptRequest& a, const runner::ImitatorModel& model,
                                                      const Dataset& d, const std::vector<std::string>& ids,
                                                      const std::vector<float>* style = nullptr, double dropout = 0,
                                                      int stage = 0);

/// The first-visit features of the official protocol (runner::FirstVisitFeatures) for a model
/// whose features depend on the style (first_token "style"): a sequence's features are computed
/// when it is first visited in a stage, with the style of that moment, as the official code's
/// style_forward fills its cache (each stage is its own run, its cache starts empty); references
/// with --cache-dropout (seeded by a.seed, the stage and the id), validation sequences without
/// (eval mode). `refs` / `val` are the lists given to runner::adapt, their features computed by
/// dataset_references with `style0` (reused while the style is still the start's in stage 0).
/// Empty for other protocols and models: the features computed once are used throughout.
runner::FirstVisitFeatures first_visit_features(const AdaptRequest& a, const runner::ImitatorModel& model,
                                                const Dataset& d, const std::vector<runner::AdaptSequence>& refs,
                                                const std::vector<runner::AdaptSequence>& val,
                                                const std::vector<float>& style0);

/// The log's record of one adaptation: stages (losses, val_losses, selected_epoch, epochs_run),
/// references, reference_frames (ground truth at 30 fps), feature_frames, validation ids.
nlohmann::json adaptation_record(const runner::AdaptResult& r, const std::vector<runner::AdaptSequence>& refs,
                                 const std::vector<std::string>& val_ids);

/// The log's "settings": every option as used (protocol defaults filled in).
nlohmann::json settings_record(const AdaptRequest& a, const runner::AdaptSettings& s, size_t lip_vertices);

/// An adapted model, ready to be written.
struct AdaptOutcome {
  std::vector<io::TensorToWrite> tensors;     ///< every tensor of the input, style and basis replaced
  std::map<std::string, std::string> metadata;  ///< the input's, plus adapted_from / subject / adapted_condition
  nlohmann::json log;                         ///< <out>.log.json: stages, losses, references, settings
  std::vector<runner::AdaptStage> stages;     ///< per-stage losses
  size_t references = 0;                      ///< reference sequences used
};

/// Loads the model and the references and adapts. \throw lipbench::Error naming the flag or file
AdaptOutcome adapt_model(const AdaptRequest& a);

/// Writes the model to `out` and the log to `<out>.log.json`: temporary files renamed together
/// (core/atomic_file.hpp). \throw IOError naming `out`
void write_adapted_model(const AdaptOutcome& o, const std::string& out);

/// The subject's lip region from the data's regions (for --lambda-lip > 0), else empty.
/// \throw InputError when lambda_lip > 0 and the data has no 'lips' region
std::vector<int32_t> adaptation_lip_region(const AdaptRequest& a, const Dataset& d);

}  // namespace lipbench::pipeline
