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

#include "core/dataset.hpp"
#include "io/safetensors.hpp"
#include "runner/adapt.hpp"
#include "runner/imitator.hpp"

namespace lipbench::pipeline {

/// The options of `lipbench adapt` (docs/CLI.md), one to one.
struct AdaptRequest {
  std::string model, data, subject, ref_sentences, out, features_npz;
  int refs = 0;
  uint64_t seed = 0;
  std::string stages = "style,basis", epochs = "300,300", order = "given";
  double lr = 1e-4, basis_lr = 0, lambda_mse = 1, lambda_vel = 10, lambda_lip = 0;
  int condition = 2;
  int threads = 0;  ///< 0 = all cores
  bool progress = true;  ///< per-stage progress bars on stderr (core/progress.hpp)
  std::string command_line;  ///< recorded in the log
};

/// Parses --stages/--epochs and checks every setting. \throw InputError naming the option
runner::AdaptSettings settings_from(const AdaptRequest& a);

/// A loss for progress lines and summaries ("%.6g").
std::string fmt_loss(double v);

/// The reference sequences `ids` of `a.subject`: viseme features computed once per reference with
/// the runner (kept in memory), ground truth strided to the model's 30 fps (60 fps → G[::2]) and
/// both truncated to the shorter (metrics::plan_alignment, as eval aligns); offsets = vertices −
/// the subject's template.
/// \throw InputError (no template, vertex count mismatch, no audio, < 2 frames, fps not a multiple)
std::vector<runner::AdaptSequence> dataset_references(const AdaptRequest& a, const runner::ImitatorModel& model,
                                                      const Dataset& d, const std::vector<std::string>& ids);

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
