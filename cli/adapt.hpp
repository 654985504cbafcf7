#pragma once
/// \file adapt.hpp
/// Pieces of `lipbench adapt` shared with `lipbench ablate` (docs/ADAPT.md): the options, their
/// checked conversion to runner::AdaptSettings, and the reference sequences of a dataset.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "core/dataset.hpp"
#include "runner/adapt.hpp"
#include "runner/imitator.hpp"

namespace lipbench::cli {

struct AdaptArgs {
  std::string model, data, subject, ref_sentences, out, features_npz;
  int refs = 0;
  uint64_t seed = 0;
  std::string stages = "style,basis", epochs = "300,300", order = "given";
  double lr = 1e-4, basis_lr = 0, lambda_mse = 1, lambda_vel = 10, lambda_lip = 0;
  int condition = 2;
  int threads = 0;  ///< 0 = all cores
  bool quiet = false;
};

/// Adds --model (required), --data, --subject, --seed, --stages, --epochs, --lr, --lambda-mse,
/// --lambda-vel, --lambda-lip, --condition, --order, --threads, --quiet; with `adapt_only` also
/// --refs, --ref-sentences, --out (required) and the hidden --features-npz.
void add_adapt_options(CLI::App* c, AdaptArgs& a, bool adapt_only);

/// Parses --stages/--epochs and checks every setting. \throw InputError naming the option
runner::AdaptSettings settings_from(const AdaptArgs& a);

/// A loss for progress lines and summaries ("%.6g").
std::string fmt_loss(double v);

/// The reference sequences `ids` of `a.subject`: viseme features computed once per reference with
/// the runner (kept in memory), ground truth strided to the model's 30 fps (60 fps → G[::2]) and
/// both truncated to the shorter, as eval aligns; offsets = vertices − the subject's template.
/// \throw InputError (no template, vertex count mismatch, no audio, < 2 frames, fps not a multiple)
std::vector<runner::AdaptSequence> dataset_references(const AdaptArgs& a, const runner::ImitatorModel& model,
                                                      const Dataset& d, const std::vector<std::string>& ids);

}  // namespace lipbench::cli
