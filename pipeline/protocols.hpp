#pragma once
/// \file protocols.hpp
/// The protocol presets of `lipbench eval --protocol` (docs/METRICS.md "Protocol presets"): one
/// codebase's evaluation script each (metrics, regions, lip source, frame rates, aggregation),
/// how a preset is applied to a request and checked against the data, and Imitator's
/// running-mean aggregation.
///
///   const ProtocolPreset& p = protocol_preset("codetalker-biwi");
///   EvalRequest a = apply_protocol(request, p);        // refuses conflicting options
///   check_preset_fits(p, dataset, a.protocol_force, warnings);
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/dataset_model.hpp"
#include "pipeline/eval_request.hpp"

namespace lipbench::pipeline {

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
  /// Sample metrics (pipeline/sample_metrics.hpp) the script computes when the predictions have
  /// `_sample_<k>` files and --sample-metrics is not given (ProbTalk3D's MEE, CE and diversity; the
  /// diversity only when every group has the 10 samples it needs).
  std::vector<std::string> sample_metrics;
  /// With `_sample_<k>` files, the ordinary metrics score only the first sample (lowest k) of each
  /// (sequence, condition), as the script's motion_set[0]; the sample metrics read every sample.
  bool first_sample_only = false;
  /// Known region hashes (Region::sha256) of the codebase's own region files: name → (sha256, file).
  std::vector<std::pair<std::string, std::pair<std::string, std::string>>> known_regions;
  std::string alignment;             ///< what the codebase does to frame counts, and what lipbench does
  std::string aggregation;           ///< how the codebase aggregates over sequences
  bool imitator_running_mean = false;  ///< also report Imitator's mean of running means
  nlohmann::json sources;            ///< [{"repository", "path", "commit"}] the facts come from
};

/// Every preset: imitator-vocaset, codetalker-biwi, codetalker-vocaset, facediffuser, 3diface,
/// torchmetrics, probtalk3d.
const std::vector<ProtocolPreset>& protocol_presets();

/// \throw OptionError("protocol", "unknown protocol 'x' (valid: ...)")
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

/// The request with the preset's choices (metrics, lip region, upper face, lip pair, prediction
/// rate). \throw InputError naming the flag (--metrics, --lip-pair, --landmark-ids, --landmarks,
/// --upper-face, --lips-region, --pred-fps) that was set and conflicts with the preset
EvalRequest apply_protocol(const EvalRequest& in, const ProtocolPreset& p);

/// Refuses `p` on data it was not made for, naming the presets that fit (the same codebase's
/// first, then those made for one dataset, then the general ones); with `force`, a warning in
/// `warnings` instead. \throw OptionError("protocol", ...)
void check_preset_fits(const ProtocolPreset& p, const Dataset& d, bool force, std::vector<std::string>& warnings);

/// A frame rate as the messages print it ("%g").
std::string fps_text(double fps);

}  // namespace lipbench::pipeline
