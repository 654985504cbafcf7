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

#include "core/dataset.hpp"
#include "io/predictions.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/scoring_engine.hpp"
#include "reports/result_json.hpp"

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
  /// Which `_sample_<k>` prediction to score when a sequence has several; -1 = every sample (each
  /// (sequence, condition, sample) is one item of the mean, docs/CLI.md "Samples").
  int64_t sample = -1;
  /// "sample" (`_sample_<k>` only) or "facediffuser" (also `_condition_<name>_<k>`, FaceDiffuser's
  /// main.py): io::ScanOptions. Any other value is an InputError naming --sample-naming.
  std::string sample_naming = "sample";
  std::string subject;     ///< subject name of an external-sequence folder
  std::string upper_face = "forehead,eye_region";  ///< regions whose union is FDD's upper face
  std::string lips_region = "lips";
  double data_fps = 0;     ///< 0 = the layout's
  double pred_fps = 30;    ///< prediction frame rate, unless a .h5 store records its own per sequence
  bool pred_fps_given = false;  ///< --pred-fps was given: a store's own fps must agree with it
  std::string pred_units = "m";  ///< "m", "cm" or "mm": the predictions' unit (converted to metres)
  bool pred_offsets = false;     ///< predictions are offsets from the subject's template (it is added)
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
};

/// One codebase's evaluation protocol, as lipbench reproduces it.
struct ProtocolPreset {
  std::string name;                  ///< --protocol value, e.g. "codetalker-biwi"
  std::string summary;               ///< one line for --help and the docs
  std::vector<std::string> metrics;  ///< metric names, report order
  std::string lips_region = "lips";  ///< region name of the lip set L
  std::string upper_face;            ///< comma list of regions whose union is U (FDD); empty = none
  std::optional<LipPair> lip_pair;   ///< fixed vertex pair, when the codebase uses one (no landmarks then)
  bool lip_landmarks = false;        ///< Imitator's barycentric landmarks 45/49 when --landmarks is given
  double pred_fps = 0;               ///< prediction frame rate the codebase writes; 0 = eval's default (30)
  double data_fps = 0;               ///< ground-truth rate the codebase reads; 0 = any (lipbench strides integer ratios)
  /// Layouts (io::detect_layout names) the preset was made for; empty = any. With `data_fps` this
  /// is what preset_fits() checks (a misfit is refused unless --protocol-force).
  std::vector<std::string> layouts;
  std::string made_for;              ///< e.g. "VOCASET (60 fps ground truth read [::2])"; messages
  /// The rates `alignment` was written for (ground truth, predictions); 0 = any rate (the text is
  /// true at every rate). At other rates the protocol block's alignment says what was done.
  double native_gt_fps = 0, native_pred_fps = 0;
  std::string script_alignment;      ///< what the codebase's script does to frame counts (alignment at other rates)
  /// The script scores every `_condition_<name>` file of a sequence (CodeTalker's test-B output):
  /// several conditions without --condition are scored as --condition all, with per-condition means.
  bool every_condition = false;
  /// The script's diversity reads only the predictions (FaceDiffuser's compute_diversity): a
  /// sequence's predictions are cut to their shortest, not to the ground truth.
  bool diversity_without_gt = false;
  /// Known region hashes (Region::sha256) of the codebase's own region files: name → (sha256, file).
  std::vector<std::pair<std::string, std::pair<std::string, std::string>>> known_regions;
  std::string alignment;             ///< what the codebase does to frame counts, and what lipbench does
  std::string aggregation;           ///< how the codebase aggregates over sequences
  bool imitator_running_mean = false;  ///< also report Imitator's mean of running means
  nlohmann::json sources;            ///< [{"repository", "path", "commit"}] the facts come from
};

/// Every preset: imitator-vocaset, codetalker-biwi, codetalker-vocaset, facediffuser, 3diface,
/// torchmetrics.
const std::vector<ProtocolPreset>& protocol_presets();

/// \throw InputError("--protocol", "unknown protocol 'x' (valid: ...)")
const ProtocolPreset& protocol_preset(const std::string& name);

/// The names of protocol_presets(), separated by '|' (help texts).
std::string protocol_names_text();

/// True when `p` was made for data of `layout` at `gt_fps` (ProtocolPreset::layouts, data_fps).
bool preset_fits(const ProtocolPreset& p, const std::string& layout, double gt_fps);

/// The protocol block's alignment text: `p.alignment` at the preset's native rates (or for a preset
/// whose text holds at any rate), else what the script does and what was done here, from the
/// ground-truth rate and the (gt stride, pred stride, pred fps) of the scored sequences.
std::string protocol_alignment_text(const ProtocolPreset& p, double gt_fps,
                                    const std::vector<std::pair<double, std::pair<int64_t, int64_t>>>& rates);

/// Imitator's aggregation (imitator/test/test_model_voca.py, process_result_dict): after sequence
/// k of N the script stores the running mean of the first k values, and prints the mean of those N
/// running means, Σ_i x_i · w_i with w_i = (1/N) Σ_{k=i..N} 1/k (1-based): early sequences weigh
/// more. The order is the data loader's, which the code leaves unfixed.
struct RunningMeanAggregate {
  double in_order = 0;         ///< over `values` in the given order
  double min_over_orders = 0;  ///< smallest over all orders (values ascending)
  double max_over_orders = 0;  ///< largest over all orders (values descending)
};
/// \throw InputError if `values` is empty
RunningMeanAggregate imitator_running_mean(const std::vector<double>& values);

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
/// \throw InputError("--sample-naming") for an unknown value
io::ScanOptions scan_options(const std::string& sample_naming);
/// scan_options(r.sample_naming)
inline io::ScanOptions scan_options(const EvalRequest& r) { return scan_options(r.sample_naming); }

/// Runs the whole evaluation. \throw lipbench::Error (InputError / FormatError naming the file or flag)
EvalRun evaluate_predictions(const EvalRequest& r);

/// FLAME's static landmark embedding: a pickle holding the arrays lmk_face_idx (L,) and
/// lmk_b_coords (L, 3). \throw FormatError naming `path` when it holds something else
struct LandmarkEmbedding {
  std::vector<int64_t> face_idx;
  std::vector<double> bary;  ///< L×3, row-major
};
LandmarkEmbedding read_landmark_embedding(const std::string& path);

/// The lip landmarks number `upper` and `lower` of `emb` placed on `faces` (Imitator's 45/49 by
/// default), each checked against V. \throw InputError naming `source` for a face or landmark
/// index out of range
std::pair<metrics::Landmark, metrics::Landmark> lip_landmarks_of(const std::vector<std::array<int32_t, 3>>& faces,
                                                                 const LandmarkEmbedding& emb, int64_t upper,
                                                                 int64_t lower, int64_t V, const std::string& source);

/// The lip-distance source (docs/CLI.md): --landmarks (+ --mesh, default the data's faces) with
/// --landmark-ids, else --lip-pair, else the regions file's lip_pair, else FLAME's 3533/3509 when
/// V = 5023. Shared by evaluation and the lip-distance plots.
struct LipSource {
  std::optional<LipPair> pair;
  std::optional<std::pair<metrics::Landmark, metrics::Landmark>> landmarks;
  nlohmann::json provenance;  ///< {"kind", "upper", "lower", "source"[, "mesh"]}
};
/// \throw InputError / FormatError naming the flag or file
LipSource resolve_lip_source(const EvalRequest& r, const Dataset& d, const std::optional<LipPair>& regions_pair,
                             const std::string& regions_source, int64_t V);

/// The ids of `split` in `d`: an unknown split or one with no sequences is an InputError naming
/// --split (and `data`).
std::vector<std::string> split_sequence_ids(const Dataset& d, const std::string& split, const std::string& data);

/// The name used for a prediction folder or store in legends and tables (folder name, or the
/// .h5 file's stem).
std::string prediction_name(const std::string& pred);

/// V of the data's sequences. \throw InputError when the data holds no sequences
int64_t vertex_count(const Dataset& d);

}  // namespace lipbench::pipeline
