#pragma once
/// \file run.hpp
/// The job of `lipbench run` (docs/RUNNER.md, docs/CLI.md "`lipbench run`"): load a model of any
/// family (runner::load_model), predict one audio file or every sequence of a dataset split, and
/// write the predictions with their run record. cli/run.cpp parses the flags and prints the summary.
///
///   pipeline::RunRequest q;
///   q.model = "biwi.pth";  q.data = "BIWI";  q.split = "test-a";  q.out = "pred";
///   pipeline::RunSummary s = pipeline::run(q);   // pred/<seq>_condition_<subject>.npy + pred/run.json
///   std::puts(s.message.c_str());
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/run_provenance.hpp"
#include "pipeline/shard.hpp"
#include "runner/model.hpp"

namespace lipbench::pipeline {

/// The condition rules (docs/RUNNER.md "Conditions").
inline constexpr const char* kRuleFixed = "fixed";                        ///< one condition for every sequence
inline constexpr const char* kRuleSeenSelf = "seen-self-unseen-all";      ///< FaceFormer's and CodeTalker's test scripts

struct RunRequest {
  std::string model;    ///< --model
  std::string arch;     ///< --arch ("" = recognised)
  std::string dataset;  ///< --dataset ("" = recognised)
  std::string vqvae;    ///< --vqvae
  std::string config;   ///< --config (comma-separated when several)
  std::string audio, templ, subject;  ///< audio mode
  std::string data, split = "test";   ///< dataset mode
  std::string out;
  std::string condition;       ///< --condition ("" = not given)
  std::string condition_rule;  ///< --condition-rule ("" = the family's official rule)
  std::string onehot;          ///< --subject-onehot (Imitator)
  int threads = 0;             ///< 0 = all cores
  bool force = false;
  /// --shard: predict only this shard's share of the split's sorted sequence ids (dataset mode),
  /// each file written atomically into `out`, which may hold the other shards' files, and the
  /// record as `out/run.shard-KKKK-of-NNNN.json` (pipeline/merge_runs.hpp); none = the whole split.
  std::optional<Shard> shard;
  bool progress = true;        ///< a progress bar (when stderr is a terminal)
  std::string command_line;    ///< for the run record
};

struct RunSummary {
  std::string message;           ///< the line `run` prints
  int64_t frames = 0;            ///< frames written, all files
  std::vector<std::string> files;  ///< the prediction files written (names inside the folder in dataset mode)
  nlohmann::json record;         ///< the run record written (run.json / the sidecar)
};

/// Runs the request. \throw InputError naming the flag or file (exit 2) before anything is written;
/// IOError naming the destination; Interrupted.
RunSummary run(const RunRequest& r);

/// The model part of the run record of a model loaded by runner::load_model (`lipbench run`'s):
/// the path, family, first_token and where it came from (the loaded file's metadata), and the
/// SHA-256 of the file mapped (valid when loaded with LoadOptions::hash), all from m.loaded():
/// no weights file is read again. The caller adds command_line, style and inputs.
RunRecordRequest model_record_request(const runner::Model& m);

/// run.json's "weights": [{"path", "sha256"}] of every file loaded (the model, CodeTalker's
/// VQ-VAE), waiting for the hashes. \throw InputError when a file could not be hashed;
/// std::logic_error for a model loaded without LoadOptions::hash
nlohmann::json weights_record(const runner::Model& m);

/// The family's official rule for choosing conditions in dataset mode, and where it is from:
/// Imitator's test_model_voca.py conditions every sequence on one subject (condition_id 2);
/// FaceFormer's main.py test() and CodeTalker's main/test_pred.py condition a subject seen in
/// training on itself and an unseen one on every training subject.
std::pair<std::string, std::string> official_condition_rule(const std::string& arch);

/// The conditions of one sequence under the seen-self-unseen-all rule: the index of `subject` in
/// `train_subjects` when it is there, else every index.
std::vector<int> seen_self_unseen_all(const std::string& subject, const std::vector<std::string>& train_subjects);

}  // namespace lipbench::pipeline
