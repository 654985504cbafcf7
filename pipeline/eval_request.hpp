#pragma once
/// \file eval_request.hpp
/// What `lipbench eval` (and every command that scores predictions) asks the evaluation job for:
/// EvalRequest, the flags of `lipbench eval` one to one (pipeline/evaluate.hpp runs it).
#include <cstdint>
#include <optional>
#include <map>
#include <string>
#include <vector>

#include "pipeline/shard.hpp"

namespace lipbench::pipeline {

/// What to evaluate; the flags of `lipbench eval` (docs/CLI.md) one to one.
struct EvalRequest {
  std::string data;        ///< ground truth: any layout io::load_dataset reads
  std::string pred;        ///< a prediction folder or .h5 store (io/predictions.hpp)
  std::string regions;     ///< region file; empty = the data's own
  /// --region NAME=FILE (repeatable, or a comma list "a=x.txt,b=y.txt"): region NAME read from FILE
  /// (an index file such as a peer's lve.txt / fdd.txt, or a .json / .pkl holding one region or
  /// one named NAME), replacing or adding to the regions of `regions` (or the data's own).
  std::vector<std::string> region_files;
  std::string lip_pair;    ///< "U,L"; empty = the regions file's, else FLAME's 3533/3509
  std::string landmarks;   ///< FLAME landmark embedding pickle (barycentric lip landmarks)
  std::string mesh;        ///< faces for `landmarks` (default: the data's)
  std::string landmark_ids = "45,49";
  std::string metrics = "all";  ///< "all" or a comma list of metrics::metric_table() names
  std::string split;       ///< empty = every predicted sequence
  std::string condition;   ///< which _condition_<name> file when a sequence has several; "all" = every one
                           ///< (each (sequence, condition) pair is scored and weighs the same)
  /// The plots' own condition of a prediction folder (report: a method its result scored with
  /// condition "all", drawn with one of them), by the folder's path; `condition` for the others.
  std::map<std::string, std::string> plot_conditions;
  /// Which `_sample_<k>` prediction to score when a sequence has several; -1 = every sample (each
  /// (sequence, condition, sample) is one item of the mean, docs/CLI.md "Samples").
  int64_t sample = -1;
  /// "sample" (`_sample_<k>` only) or "facediffuser" (also `_condition_<name>_<k>`, FaceDiffuser's
  /// main.py): io::ScanOptions. Any other value is an InputError naming --sample-naming.
  std::string sample_naming = "sample";
  std::string subject;     ///< subject name of an external-sequence folder
  std::string upper_face = "forehead,eye_region";  ///< regions whose union is FDD's upper face
  std::string lips_region = "lips";
  /// A FLAME model file (FLAME 2020 generic_model.pkl, FLAME 2023, or a .npz with the same keys;
  /// io/flame_model.hpp): turns a parameter dataset's ground truth (3D MEAD, "3dmead") into
  /// vertices, one sequence at a time (preprocess/mead_layout.hpp), and the prediction files of
  /// `pred_params`. Required for either.
  std::string flame_model;
  double data_fps = 0;     ///< 0 = the layout's
  double pred_fps = 30;    ///< prediction frame rate, unless a .h5 store records its own per sequence
  bool pred_fps_given = false;  ///< --pred-fps was given: a store's own fps must agree with it
  std::string pred_units = "m";  ///< "m", "cm" or "mm": the predictions' unit (converted to metres)
  bool pred_offsets = false;     ///< predictions are offsets from the subject's template (it is added)
  /// --pred-params LAYOUT: the prediction files are FLAME parameters in LAYOUT (3dmead,
  /// diffposetalk, beat2, flame:BLOCKS; pipeline/param_predictions.hpp); "" = vertex files
  std::string pred_params;
  /// --basis PATH / --basis-channels ORDER: the blendshape basis of a `blendshapes:` layout and the
  /// channel names of an .npz basis's rows ("" = emotalk; io/blendshape_basis.hpp)
  std::string pred_basis, pred_basis_channels;
  bool no_sanity_checks = false; ///< skip the scale/offset/frame-rate checks (pipeline/prediction_checks.hpp)
  /// "" or "linear" (--pred-resample): a prediction whose rate and the ground truth's are not in an
  /// integer ratio is interpolated to the ground truth's rate (pipeline/prediction_checks.hpp)
  std::string pred_resample;
  bool require_complete = false; ///< missing or unmatched sequences are an error, not a warning
  int threads = 0;         ///< 0 = all cores; results are identical for any count
  bool progress = true;    ///< a progress bar on stderr (core/progress.hpp) while scoring
  std::string command_line;  ///< recorded as lipbench.command in the JSON
  /// A protocol preset (protocol_presets(); docs/METRICS.md "Protocol presets"): the metrics,
  /// regions, lip source and prediction rate of one codebase's evaluation script. Empty = none.
  /// With a protocol, `metrics`, `lip_pair`, `landmark_ids`, `upper_face` and `lips_region` must
  /// keep their defaults and a given `pred_fps` must equal the preset's: anything else is an
  /// InputError naming the flag (exit 2).
  std::string protocol;
  /// Score with `protocol` although the data's layout or ground-truth rate is not the one the
  /// preset was made for (a warning, and "forced": true in the protocol block).
  bool protocol_force = false;
  /// Metrics over the several predictions of each sequence: a comma list of diversity_facediffuser,
  /// mee_probtalk3d, ce_probtalk3d (metrics/samples.hpp). With `_sample_<k>` files the predictions
  /// of a group are the samples of one (sequence, condition) (and `sample` must stay -1); without
  /// them, the conditions of a sequence (condition "all" needed). Written as the result JSON's
  /// top-level "sample_metrics"; empty = none.
  std::string sample_metrics;
  /// --shard K/N: score only shard K of N of the job's sequences (pipeline/shard.hpp; docs/SCALE.md)
  /// and add the `shard` block `lipbench merge` needs; unset = the whole job, no shard block (1/1
  /// still writes one).
  std::optional<Shard> shard;
};

}  // namespace lipbench::pipeline
