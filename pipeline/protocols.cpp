#include "pipeline/protocols.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "pipeline/peer_sources.hpp"

namespace lipbench::pipeline {
namespace {

using namespace peer;  // the repositories and commits (pipeline/peer_sources.hpp)
// Region::sha256 of the sorted unique indices of the codebases' own region files.
constexpr const char* kBiwiLveSha = "e1e480069d386e98a8b6922e2fb556bb88c02c8c210d3ee40e37654e273a0916";  // 4996 vertices
constexpr const char* kBiwiFddSha = "bc0842a5d16ac1775cab4ed26daabfb2b66937aae0ad2b742c6a47a974b6a573";  // 7784 vertices
constexpr const char* kFdVocaLveSha = "ae3ba8567bb60023182b58a604c827ae3fda1e8307330756c2c017425cca807b";  // 428 vertices
constexpr const char* kFdVocaFddSha = "08f089cc558f8c34bdb6ce8915d88c72f46f3fde2cab252cd9fd7190e6b0d6c6";  // 1501 vertices
// FaceDiffuser's Multiface masks as its compute_objective_metrics.py thresholds them (weight > 0.1,
// > 0.4), which is what the multiface layout reads (io/dataset_loader.hpp).
constexpr const char* kFdMultifaceLipsSha = "f13c0bd47c797cb65018a162433d74fa350cad43ea00e1a674b083f93c47d9cc";  // 1438 vertices
// ProbTalk3D's datasets/regions/lve.txt and fdd.txt (evaluation.py's region_path) are, index for
// index, FaceDiffuser's data/vocaset/regions files: the same hashes.
constexpr const char* kProbTalk3DAtHead = "c7d157a6a17676f15414912acc93075bf7e9e981";  // evaluation.py unchanged since 277ebf3
constexpr const char* kFdMultifaceUpperSha = "ff3d3f7717402ea78fe3861b67e8ca250e395901f6ea11a14e9accd34d2017c6";  // 656 vertices

/// What a VOCASET preset is made for: VOCASET's layouts (io::detect_layout; an .h5 store records
/// no layout, its rate decides), 60 fps ground truth, the scripts' 30 fps predictions.
void made_for_vocaset(ProtocolPreset& p) {
  p.layouts = {"vocaset_raw", "faceformer", "h5"};
  p.data_fps = 60;
  p.made_for = "VOCASET (60 fps ground truth read [::2])";
  p.native_gt_fps = 60;
  p.native_pred_fps = 30;
}

std::vector<ProtocolPreset> make_presets() {
  std::vector<ProtocolPreset> out;
  {
    ProtocolPreset p;
    p.name = "imitator-vocaset";
    p.summary = "Imitator's test_model_voca.py: l2_face, l2_lip_imitator, lip_max on FLAME lips, gt[::2]";
    p.metrics = {"lip_max", "l2_lip_imitator", "l2_face"};
    p.alignment = "ground truth read with [::2] (60 -> 30 fps), then cut to the prediction's length (lipbench: both to the shorter)";
    p.aggregation = "the script prints a mean of running means in data-loader order; 'value' is the plain mean over "
                    "sequences, protocol.imitator_running_mean gives the script's figure in lipbench's sequence order "
                    "and its range over all orders";
    p.imitator_running_mean = true;
    made_for_vocaset(p);
    p.script_alignment = "Imitator's script reads the ground truth with [::2] (60 -> 30 fps) and cuts it to the prediction's length";
    p.sources = {src(kImitator, "imitator/test/test_model_voca.py", kImitatorCommit),
                 src(kImitator, "imitator/utils/losses.py", kImitatorCommit),
                 src(kImitator, "imitator/data/data_loader_actor_wise_custom_init.py", kImitatorCommit)};
    out.push_back(std::move(p));
  }
  {
    ProtocolPreset p;
    p.name = "codetalker-biwi";
    p.summary = "CodeTalker's main/cal_metric.py on BIWI: lve_codetalker (pooled) and fdd_codetalker, 25 fps both sides";
    p.metrics = {"lve_codetalker", "fdd_codetalker"};
    p.upper_face = "upper_face";
    p.pred_fps = 25;
    p.data_fps = 25;
    p.layouts = {"biwi", "faceformer", "h5"};
    p.made_for = "BIWI (25 fps ground truth and predictions)";
    p.native_gt_fps = 25;
    p.native_pred_fps = 25;
    p.script_alignment = "CodeTalker's script reads both at 25 fps and cuts the prediction to the ground truth's length";
    p.every_condition = true;
    p.known_regions = {{"lips", {kBiwiLveSha, "Doubiiu/CodeTalker BIWI/regions/lve.txt"}},
                       {"upper_face", {kBiwiFddSha, "Doubiiu/CodeTalker BIWI/regions/fdd.txt"}}};
    p.alignment = "no stride (25 fps ground truth and predictions); the prediction cut to the ground truth's length "
                  "(lipbench: both to the shorter)";
    p.aggregation = "LVE: one mean over all frames of all sequences; FDD: mean over sequences";
    p.sources = {src(kCodeTalker, "main/cal_metric.py", kCodeTalkerCommit),
                 src(kCodeTalker, "BIWI/regions/lve.txt", kCodeTalkerCommit),
                 src(kCodeTalker, "BIWI/regions/fdd.txt", kCodeTalkerCommit)};
    out.push_back(std::move(p));
  }
  {
    ProtocolPreset p;
    p.name = "codetalker-vocaset";
    p.summary = "CodeTalker's cal_metric.py formulas on VOCASET: lve_codetalker (pooled) and fdd_codetalker, gt[::2]";
    p.metrics = {"lve_codetalker", "fdd_codetalker"};
    p.upper_face = "forehead,eye_region";
    made_for_vocaset(p);
    p.script_alignment = "CodeTalker's data loader reads the ground truth with [::2] (60 -> 30 fps) and cal_metric.py cuts "
                         "the prediction to the ground truth's length";
    p.alignment = "ground truth read with [::2] (60 -> 30 fps) as CodeTalker's data loader does; the prediction cut to "
                  "the ground truth's length (lipbench: both to the shorter)";
    p.aggregation = "LVE: one mean over all frames of all sequences; FDD: mean over sequences";
    p.sources = {src(kCodeTalker, "main/cal_metric.py", kCodeTalkerCommit),
                 src(kCodeTalker, "dataset/data_loader.py", kCodeTalkerCommit)};
    out.push_back(std::move(p));
  }
  {
    ProtocolPreset p;
    p.name = "facediffuser";
    p.summary = "FaceDiffuser's compute_objective_metrics.py: mve_pooled, lve_codetalker, fdd_codetalker, fdd_abs";
    p.metrics = {"lve_codetalker", "fdd_codetalker", "fdd_abs", "mve_pooled"};
    p.upper_face = "upper_face";
    p.known_regions = {{"lips", {kBiwiLveSha, "BIWI regions/lve.txt (as Doubiiu/CodeTalker's)"}},
                       {"lips", {kFdVocaLveSha, "uuembodiedsocialai/FaceDiffuser data/vocaset/regions/lve.txt"}},
                       {"upper_face", {kBiwiFddSha, "BIWI regions/fdd.txt (as Doubiiu/CodeTalker's)"}},
                       {"lips", {kFdMultifaceLipsSha, "uuembodiedsocialai/FaceDiffuser data/multiface/regions/weighted_mouth_mask.txt (weight > 0.1)"}},
                       {"upper_face", {kFdVocaFddSha, "uuembodiedsocialai/FaceDiffuser data/vocaset/regions/fdd.txt"}},
                       {"upper_face", {kFdMultifaceUpperSha, "uuembodiedsocialai/FaceDiffuser data/multiface/regions/forehead_mask.txt (weight > 0.4)"}}};
    p.layouts = {"vocaset_raw", "faceformer", "biwi", "multiface", "h5"};
    p.made_for = "VOCASET, BIWI and Multiface";
    p.diversity_without_gt = true;
    p.alignment = "prediction and ground truth cut to the shorter, at the files' own rates (lipbench strides an "
                  "integer frame-rate ratio first)";
    p.aggregation = "MVE and LVE: one mean over all frames of all sequences; FDD and ABS FDD: mean over sequences";
    p.sources = {src(kFaceDiffuser, "evaluation/compute_objective_metrics.py", kFaceDiffuserCommit)};
    out.push_back(std::move(p));
  }
  {
    ProtocolPreset p;
    p.name = "3diface";
    p.summary = "3DiFACE's Custom_errors metrics: lip_sync, lve_3diface, lip_max, dtw_face_3diface, lip_distance_bias, "
                "l2_face, l2_lip_imitator";
    p.metrics = {"lip_sync", "lip_max", "l2_lip_imitator", "l2_face", "lve_3diface", "dtw_face_3diface", "lip_distance_bias"};
    p.lip_landmarks = true;
    made_for_vocaset(p);
    p.script_alignment = "3DiFACE's metrics take the ground truth at 30 fps ([::2] of 60 fps) and cut both to the shorter";
    p.alignment = "ground truth at 30 fps ([::2] of 60 fps), both cut to the shorter";
    p.aggregation = "mean over sequences";
    p.sources = {src(k3DiFACE, "face_animation_model/utils/losses.py", k3DiFACECommit),
                 src(k3DiFACE, "face_animation_model/utils/dtw.py", k3DiFACECommit)};
    out.push_back(std::move(p));
  }
  {
    ProtocolPreset p;
    p.name = "torchmetrics";
    p.summary = "torchmetrics' LipVertexError module: lve_codetalker (frames of all updates concatenated)";
    p.metrics = {"lve_codetalker"};
    p.alignment = "each update cuts both to the shorter, no stride (lipbench strides an integer frame-rate ratio first)";
    p.aggregation = "one mean over all frames of all sequences";
    // 5b8b757: pull request #3090 as merged into master (its branch commits 1f7849e, 065b511 are not on master)
    p.sources = {src(kTorchmetrics, "src/torchmetrics/multimodal/lve.py", kTorchmetricsCommit),
                 src(kTorchmetrics, "src/torchmetrics/functional/multimodal/lve.py",
                     kTorchmetricsCommit)};
    out.push_back(std::move(p));
  }
  {
    ProtocolPreset p;
    p.name = "probtalk3d";
    p.summary = "ProbTalk3D's evaluation.py: mve_pooled, lve_codetalker (pooled), fdd_codetalker on its lve.txt/fdd.txt; "
                "with _sample_<k> files also mee_probtalk3d, ce_probtalk3d, diversity_probtalk3d";
    p.metrics = {"mve_pooled", "lve_codetalker", "fdd_codetalker"};
    p.upper_face = "upper_face";
    p.known_regions = {{"lips", {kFdVocaLveSha, "uuembodiedsocialai/ProbTalk3D datasets/regions/lve.txt (= FaceDiffuser's data/vocaset/regions/lve.txt)"}},
                       {"upper_face", {kFdVocaFddSha, "uuembodiedsocialai/ProbTalk3D datasets/regions/fdd.txt (= FaceDiffuser's data/vocaset/regions/fdd.txt)"}}};
    // configs/data/mead_pred.yaml: video_framerate 25; the 3D MEAD layout (3dmead) and FaceFormer-like
    // folders or stores read at 25 fps
    p.layouts = {"3dmead", "faceformer", "h5"};
    p.pred_fps = 25;
    p.data_fps = 25;
    p.native_gt_fps = 25;
    p.native_pred_fps = 25;
    p.made_for = "3D MEAD (25 fps ground truth and predictions, FLAME vertices)";
    p.sample_metrics = {"mee_probtalk3d", "ce_probtalk3d", "diversity_probtalk3d"};
    p.first_sample_only = true;
    p.alignment = "25 fps on both sides, no stride; the ground truth cut to the first sample's length (the script "
                  "asserts every sample is as long); lipbench: both cut to the shorter";
    p.script_alignment = "ProbTalk3D's script reads 25 fps parameters on both sides and cuts the ground truth to the "
                         "first sample's length";
    p.aggregation = "MVE, LVE, MEE, CE: one mean over all frames of all sequences; FDD (signed) and diversity: mean over "
                    "sequences; MVE, LVE and FDD on the first sample of each sequence (motion_set[0]), FDD against one "
                    "template for every sequence (datasets/flame_zero_pose.npy; lipbench: the data's template of the subject)";
    p.sources = {src(kProbTalk3D, "evaluation.py", kProbTalk3DAtHead),
                 src(kProbTalk3D, "configs/evaluation.yaml", kProbTalk3DAtHead),
                 src(kProbTalk3D, "datasets/regions/lve.txt", kProbTalk3DAtHead),
                 src(kProbTalk3D, "datasets/regions/fdd.txt", kProbTalk3DAtHead)};
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace

std::string fps_text(double f) { return format_string("%g", f); }

EvalRequest apply_protocol(const EvalRequest& in, const ProtocolPreset& p) {
  const EvalRequest def;
  auto refuse = [&](const char* option, const std::string& what) {
    throw OptionError(option, "cannot be combined with " + option_ref("protocol") + " " + p.name + ", which sets " + what);
  };
  std::string names;
  for (const auto& m : p.metrics) names += (names.empty() ? "" : ",") + m;
  if (in.metrics != def.metrics) refuse("metrics", "the metrics (" + names + ")");
  if (!in.lip_pair.empty()) refuse("lip_pair", "the lip source");
  if (in.landmark_ids != def.landmark_ids) refuse("landmark_ids", "the lip landmarks");
  if (!in.landmarks.empty() && !p.lip_landmarks) refuse("landmarks", "the lip source");
  if (in.upper_face != def.upper_face) refuse("upper_face", "the upper-face regions");
  if (in.lips_region != def.lips_region) refuse("lips_region", "the lip region");
  if (p.pred_fps > 0 && in.pred_fps_given && in.pred_fps != p.pred_fps)
    refuse("pred_fps", "the prediction frame rate (" + fps_text(p.pred_fps) + ")");
  EvalRequest a = in;
  a.metrics = names;
  a.lips_region = p.lips_region;
  if (!p.upper_face.empty()) a.upper_face = p.upper_face;
  if (p.lip_pair) a.lip_pair = std::to_string(p.lip_pair->upper) + "," + std::to_string(p.lip_pair->lower);
  if (p.pred_fps > 0) a.pred_fps = p.pred_fps;
  return a;
}

const std::vector<ProtocolPreset>& protocol_presets() {
  static const std::vector<ProtocolPreset> presets = make_presets();
  return presets;
}

std::string protocol_names_text() {
  std::string s;
  for (const auto& p : protocol_presets()) s += (s.empty() ? "" : "|") + p.name;
  return s;
}

bool preset_fits(const ProtocolPreset& p, const std::string& layout, double gt_fps) {
  if (!p.layouts.empty() && std::find(p.layouts.begin(), p.layouts.end(), layout) == p.layouts.end()) return false;
  return p.data_fps <= 0 || std::abs(gt_fps - p.data_fps) <= 1e-9;
}

void check_preset_fits(const ProtocolPreset& p, const Dataset& d, bool force, std::vector<std::string>& warnings) {
  if (preset_fits(p, d.layout, d.fps)) return;
  const std::string family = p.name.substr(0, p.name.find('-'));
  std::vector<std::string> fit[3];
  for (const auto& q : protocol_presets()) {
    if (q.name == p.name || !preset_fits(q, d.layout, d.fps)) continue;
    const bool same = q.name.substr(0, q.name.find('-')) == family;
    fit[same ? 0 : !q.layouts.empty() ? 1 : 2].push_back(q.name);
  }
  std::vector<std::string> names;
  for (const auto& f : fit) names.insert(names.end(), f.begin(), f.end());
  const std::string data = d.layout + " at " + fps_text(d.fps) + " fps";
  if (force) {
    warnings.push_back("protocol " + p.name + " is for " + p.made_for + " and was forced (--protocol-force) on " + d.layout +
                       " data at " + fps_text(d.fps) + " fps: values are not comparable with its tables");
    return;
  }
  std::string use;
  if (!names.empty()) {
    use = ": use " + option_ref("protocol") + " " + names.front();
    if (names.size() > 1) {
      use += " (also fit: ";
      for (size_t i = 1; i < names.size(); ++i) use += (i > 1 ? ", " : "") + names[i];
      use += ")";
    }
  }
  // A rate the folder does not record (a FaceFormer-layout folder is read at 60 fps by default).
  std::string rate_hint;
  if (p.data_fps > 0 && std::abs(d.fps - p.data_fps) > 1e-9 &&
      (p.layouts.empty() || std::find(p.layouts.begin(), p.layouts.end(), d.layout) != p.layouts.end()))
    rate_hint = "; pass " + option_ref("data_fps") + " " + fps_text(p.data_fps) + " if its files are at that rate";
  throw OptionError("protocol", "protocol " + p.name + " is for " + p.made_for + "; this data is " + data + use +
                                     rate_hint + " (" + option_ref("protocol_force") + " to insist)");
}

namespace {

std::string stride_text(int64_t gt_stride, int64_t pred_stride) {
  if (gt_stride > 1) return "ground truth read with [::" + std::to_string(gt_stride) + "]";
  if (pred_stride > 1) return "predictions read with [::" + std::to_string(pred_stride) + "]";
  return "no stride";
}

}  // namespace

std::string protocol_alignment_text(const ProtocolPreset& p, double gt_fps,
                                    const std::vector<std::pair<double, std::pair<int64_t, int64_t>>>& rates) {
  const bool native = std::all_of(rates.begin(), rates.end(), [&](const auto& r) {
    return std::abs(gt_fps - p.native_gt_fps) <= 1e-9 && std::abs(r.first - p.native_pred_fps) <= 1e-9;
  });
  if (p.native_gt_fps <= 0 || native || p.script_alignment.empty()) return p.alignment;
  // What was done here: each distinct (prediction rate, strides), in order of appearance.
  std::vector<std::string> done;
  for (const auto& [pred_fps, strides] : rates) {
    const std::string t = fps_text(pred_fps) + " fps predictions, " + stride_text(strides.first, strides.second);
    if (std::find(done.begin(), done.end(), t) == done.end()) done.push_back(t);
  }
  std::string here;
  for (size_t i = 0; i < done.size(); ++i) here += (i ? "; " : "") + done[i];
  return p.script_alignment + "; here: " + fps_text(gt_fps) + " fps ground truth, " + here +
         ", both cut to the shorter";
}

const ProtocolPreset& protocol_preset(const std::string& name) {
  for (const auto& p : protocol_presets())
    if (p.name == name) return p;
  throw OptionError("protocol", "unknown protocol '" + name + "' (valid: " + protocol_names_text() + ")");
}

RunningMeanAggregate imitator_running_mean(const std::vector<double>& values) {
  if (values.empty()) throw InputError(InputName("sequences"), "none to aggregate");
  const size_t n = values.size();
  // w_i = (1/N) Σ_{k=i..N} 1/k, 1-based; decreasing in i.
  std::vector<double> w(n);
  double tail = 0;
  for (size_t k = n; k >= 1; --k) {
    tail += 1.0 / static_cast<double>(k);
    w[k - 1] = tail / static_cast<double>(n);
  }
  auto weigh = [&](const std::vector<double>& x) {
    double s = 0;
    for (size_t i = 0; i < n; ++i) s += x[i] * w[i];
    return s;
  };
  RunningMeanAggregate r;
  // In order, as the script does it: the running mean after each sequence, then their mean.
  double sum = 0, sum_of_means = 0;
  for (size_t k = 0; k < n; ++k) {
    sum += values[k];
    sum_of_means += sum / static_cast<double>(k + 1);
  }
  r.in_order = sum_of_means / static_cast<double>(n);
  std::vector<double> x = values;
  std::sort(x.begin(), x.end());
  r.min_over_orders = weigh(x);  // smallest values on the largest weights
  std::reverse(x.begin(), x.end());
  r.max_over_orders = weigh(x);
  return r;
}

}  // namespace lipbench::pipeline
