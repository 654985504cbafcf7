#pragma once
/// \file evaluate.hpp
/// The evaluation pipeline behind `lipbench eval`, and behind every command that scores a
/// method's predictions (leaderboard, ablate): load the ground truth, pick the regions and the
/// lip-distance source, match the predictions to the split, score them in parallel with the
/// metrics library, and build the result JSON (docs/CLI.md "Result JSON"). Nothing is printed
/// and nothing is written: notes and warnings come back in the result.
///
///   pipeline::EvalRequest r;
///   r.data = "/data/vocaset";  r.pred = "out/faceformer";  r.split = "test";
///   r.command_line = "lipbench eval ...";           // recorded in provenance
///   pipeline::EvalRun run = pipeline::evaluate_predictions(r);
///   for (const auto& w : run.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
///   std::string json = run.json.dump(2);
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/dataset_model.hpp"
#include "io/predictions.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/scoring_engine.hpp"
#include "pipeline/eval_request.hpp"
#include "pipeline/lip_source.hpp"
#include "pipeline/prediction_checks.hpp"
#include "pipeline/protocols.hpp"
#include "reports/result_json.hpp"

namespace lipbench::pipeline {

struct EvalRun {
  metrics::EvalOutcome outcome;
  nlohmann::json json;                ///< the result JSON (with "missing", "unmatched" and every warning)
  std::vector<std::string> missing;   ///< ground-truth sequences of the split without a prediction
  std::vector<std::string> unmatched; ///< predictions without ground truth (not scored)
  std::string method;                 ///< name for tables: the prediction folder's name
  std::vector<std::string> notes;     ///< informational lines (the data that was read, ignored files)
  std::vector<std::string> warnings;  ///< what the user should look at (skipped metrics, missing sequences, ...)
};

/// Fills what the data's layout implies and the flags left open (io::layout_defaults): BIWI's
/// predictions at 25 fps unless --pred-fps was given, FDD's upper face `upper_face` (fdd.txt)
/// unless --upper-face was given. Nothing changes for the VOCASET layouts.
void apply_layout_defaults(EvalRequest& r, const Dataset& d);

/// The io::ScanOptions of a --sample-naming value (sample | facediffuser).
/// \throw OptionError("sample_naming") for an unknown value
io::ScanOptions scan_options(const std::string& sample_naming);
/// scan_options(r.sample_naming), scanning for .npz files when r.pred_params is an .npz layout.
/// \throw OptionError("pred_params") for an unknown layout
io::ScanOptions scan_options(const EvalRequest& r);

/// The prediction options of `r` (pipeline/prediction_checks.hpp).
inline PredictionFlags prediction_flags(const EvalRequest& r) {
  return {r.pred_units, r.pred_offsets, r.pred_fps, r.pred_fps_given, !r.no_sanity_checks, r.pred_resample,
          r.pred_params, r.flame_model, r.pred_basis, r.pred_basis_channels};
}
/// prediction_conventions(prediction_flags(r)). \throw InputError as prediction_conventions
inline PredictionConventions prediction_conventions(const EvalRequest& r) { return prediction_conventions(prediction_flags(r)); }

/// Runs the whole evaluation. \throw lipbench::Error (InputError / FormatError naming the file or flag)
EvalRun evaluate_predictions(const EvalRequest& r);

/// The ids of `split` in `d`: an unknown split or one with no sequences is an InputError naming
/// --split (and `data`).
std::vector<std::string> split_sequence_ids(const Dataset& d, const std::string& split, const std::string& data);

/// The name used for a prediction folder or store in legends and tables (folder name, or the
/// .h5 file's stem).
std::string prediction_name(const std::string& pred);

/// V of the data's sequences. \throw InputError when the data holds no sequences
int64_t vertex_count(const Dataset& d);

}  // namespace lipbench::pipeline
