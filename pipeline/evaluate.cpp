#include "pipeline/evaluate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <climits>
#include <map>
#include <set>
#include <thread>

#include "core/error.hpp"
#include "core/sha256.hpp"
#include "core/strings.hpp"
#include "io/dataset.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "io/pickle.hpp"
#include "io/predictions.hpp"
#include "io/regions.hpp"
#include "metrics/sequence_scorer.hpp"
#include "metrics/alignment.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/samples.hpp"
#include "pipeline/peer_sources.hpp"
#include "pipeline/prediction_checks.hpp"
#include "pipeline/printed_scale.hpp"
#include "pipeline/result_paths.hpp"
#include "pipeline/run_provenance.hpp"

namespace lipbench::pipeline {
namespace {

std::pair<int64_t, int64_t> parse_pair(const std::string& s, const std::string& flag) {
  auto parts = split_commas(s);
  try {
    size_t a = 0, b = 0;
    if (parts.size() == 2) {
      long long u = std::stoll(parts[0], &a), l = std::stoll(parts[1], &b);
      if (a == parts[0].size() && b == parts[1].size() && u >= 0 && l >= 0) return {u, l};
    }
  } catch (const std::exception&) {
  }
  throw InputError(flag, "expected two non-negative integers 'U,L', got '" + s + "'");
}

/// A short manifest hash of the ground truth: the files that were read, with sizes (hashing the
/// GB-sized vertex data would dominate eval's run time). Documented in docs/CLI.md.
std::string data_manifest_sha256(const Dataset& d, const std::vector<std::string>& ids) {
  namespace fs = std::filesystem;
  std::set<std::string> files;
  for (const auto& id : ids) files.insert(d.sequences.at(id).source);
  if (!d.regions_source.empty()) files.insert(d.regions_source);
  Sha256 h;
  for (const auto& f : files) {
    std::error_code ec;
    auto size = fs::file_size(f, ec);
    std::string line = fs::path(f).filename().string() + " " + std::to_string(ec ? 0 : size) + "\n";
    h.update(line.data(), line.size());
  }
  for (const auto& id : ids) {
    std::string line = id + " " + std::to_string(d.sequences.at(id).vertices.frames) + "\n";
    h.update(line.data(), line.size());
  }
  return h.hex();
}

}  // namespace

// ---- protocol presets (docs/METRICS.md, "Protocol presets") ----

namespace {

using namespace peer;  // the repositories and commits (pipeline/peer_sources.hpp)
constexpr auto src = peer::source;
// Region::sha256 of the sorted unique indices of the codebases' own region files.
constexpr const char* kBiwiLveSha = "e1e480069d386e98a8b6922e2fb556bb88c02c8c210d3ee40e37654e273a0916";  // 4996 vertices
constexpr const char* kBiwiFddSha = "bc0842a5d16ac1775cab4ed26daabfb2b66937aae0ad2b742c6a47a974b6a573";  // 7784 vertices
constexpr const char* kFdVocaLveSha = "ae3ba8567bb60023182b58a604c827ae3fda1e8307330756c2c017425cca807b";  // 428 vertices
constexpr const char* kFdVocaFddSha = "08f089cc558f8c34bdb6ce8915d88c72f46f3fde2cab252cd9fd7190e6b0d6c6";  // 1501 vertices
// FaceDiffuser's Multiface masks as its compute_objective_metrics.py thresholds them (weight > 0.1,
// > 0.4), which is what the multiface layout reads (io/dataset.hpp).
constexpr const char* kFdMultifaceLipsSha = "f13c0bd47c797cb65018a162433d74fa350cad43ea00e1a674b083f93c47d9cc";  // 1438 vertices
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
  return out;
}

std::string fps_text(double f) { return format_string("%g", f); }

/// The request with the preset's choices; explicit conflicting flags are refused.
EvalRequest apply_protocol(const EvalRequest& in, const ProtocolPreset& p) {
  const EvalRequest def;
  auto refuse = [&](const char* flag, const std::string& what) {
    throw InputError(flag, "cannot be combined with --protocol " + p.name + ", which sets " + what);
  };
  std::string names;
  for (const auto& m : p.metrics) names += (names.empty() ? "" : ",") + m;
  if (in.metrics != def.metrics) refuse("--metrics", "the metrics (" + names + ")");
  if (!in.lip_pair.empty()) refuse("--lip-pair", "the lip source");
  if (in.landmark_ids != def.landmark_ids) refuse("--landmark-ids", "the lip landmarks");
  if (!in.landmarks.empty() && !p.lip_landmarks) refuse("--landmarks", "the lip source");
  if (in.upper_face != def.upper_face) refuse("--upper-face", "the upper-face regions");
  if (in.lips_region != def.lips_region) refuse("--lips-region", "the lip region");
  if (p.pred_fps > 0 && in.pred_fps_given && in.pred_fps != p.pred_fps)
    refuse("--pred-fps", "the prediction frame rate (" + fps_text(p.pred_fps) + ")");
  EvalRequest a = in;
  a.metrics = names;
  a.lips_region = p.lips_region;
  if (!p.upper_face.empty()) a.upper_face = p.upper_face;
  if (p.lip_pair) a.lip_pair = std::to_string(p.lip_pair->upper) + "," + std::to_string(p.lip_pair->lower);
  if (p.pred_fps > 0) a.pred_fps = p.pred_fps;
  return a;
}

}  // namespace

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

namespace {

/// Refuses `p` on data it was not made for (exit 2), naming the presets that fit: the same
/// codebase's first, then those made for one dataset, then the general ones.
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
    use = ": use --protocol " + names.front();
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
    rate_hint = "; pass --data-fps " + fps_text(p.data_fps) + " if its files are at that rate";
  throw InputError("--protocol", "protocol " + p.name + " is for " + p.made_for + "; this data is " + data + use +
                                     rate_hint + " (--protocol-force to insist)");
}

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
  throw InputError("--protocol", "unknown protocol '" + name + "' (valid: " + protocol_names_text() + ")");
}

RunningMeanAggregate imitator_running_mean(const std::vector<double>& values) {
  if (values.empty()) throw InputError("", "no sequences to aggregate");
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

LandmarkEmbedding read_landmark_embedding(const std::string& path) {
  io::PyValue emb = io::read_pickle(path);
  const io::PyValue* fi = emb.get("lmk_face_idx");
  const io::PyValue* bc = emb.get("lmk_b_coords");
  if (!fi || !bc || !fi->is_array() || !bc->is_array())
    throw FormatError(path, "expected a dict with arrays 'lmk_face_idx' and 'lmk_b_coords'");
  return {fi->as_array().to_int64(), bc->as_array().to_double()};
}

std::pair<metrics::Landmark, metrics::Landmark> lip_landmarks_of(const std::vector<std::array<int32_t, 3>>& faces,
                                                                 const LandmarkEmbedding& emb, int64_t upper,
                                                                 int64_t lower, int64_t V, const std::string& source) {
  try {
    const std::vector<metrics::Landmark> lm = metrics::landmarks_from_embedding(faces, emb.face_idx, emb.bary);
    if (upper < 0 || lower < 0 || upper > INT32_MAX || lower > INT32_MAX)
      throw InputError("", "lip landmark " + std::to_string(upper < 0 || upper > INT32_MAX ? upper : lower) +
                               " is outside [0, " + std::to_string(lm.size()) + ") of the landmark embedding");
    auto out = metrics::imitator_lip_landmarks(lm, static_cast<int>(upper), static_cast<int>(lower));
    metrics::check_landmark(out.first, V, "upper lip landmark");
    metrics::check_landmark(out.second, V, "lower lip landmark");
    return out;
  } catch (const Error& e) {
    throw InputError(source, e.reason());
  }
}

LipSource resolve_lip_source(const EvalRequest& a, const Dataset& d, const std::optional<LipPair>& regions_pair,
                             const std::string& regions_source, int64_t V) {
  LipSource out;
  if (!a.landmarks.empty()) {
    std::vector<std::array<int32_t, 3>> faces = d.faces;
    std::string mesh_src = d.path;
    if (!a.mesh.empty()) {
      faces = io::read_mesh(a.mesh).faces;
      mesh_src = a.mesh;
    }
    if (faces.empty()) throw InputError(a.landmarks, "barycentric landmarks need the mesh faces: pass --mesh");
    const LandmarkEmbedding emb = read_landmark_embedding(a.landmarks);
    auto [u, l] = parse_pair(a.landmark_ids, "--landmark-ids");
    out.landmarks = lip_landmarks_of(faces, emb, u, l, V, a.landmarks);
    out.provenance = {{"kind", "barycentric_landmarks"}, {"upper", u}, {"lower", l}, {"source", a.landmarks},
                       {"mesh", mesh_src}};
  } else {
    LipPair lp;
    std::string src;
    if (!a.lip_pair.empty()) {
      auto [u, l] = parse_pair(a.lip_pair, "--lip-pair");
      lp = {static_cast<int32_t>(u), static_cast<int32_t>(l)};
      src = "--lip-pair";
    } else if (regions_pair) {
      lp = *regions_pair;
      src = regions_source;
    } else if (V == 5023) {
      lp = {metrics::kFlameUpperLipVertex, metrics::kFlameLowerLipVertex};
      src = "FLAME default (3533/3509)";
    } else {
      throw InputError(a.data, "no lip pair: the mesh has " + std::to_string(V) +
                                   " vertices (not FLAME's 5023) and the regions file has no lip_pair; pass --lip-pair U,L");
    }
    if (lp.upper >= V || lp.lower >= V)
      throw InputError(src, "lip pair " + std::to_string(lp.upper) + "," + std::to_string(lp.lower) +
                                " outside [0, " + std::to_string(V) + ")");
    out.pair = lp;
    out.provenance = {{"kind", "vertex_pair"}, {"upper", lp.upper}, {"lower", lp.lower}, {"source", src}};
  }
  return out;
}

void apply_layout_defaults(EvalRequest& r, const Dataset& d) {
  const io::LayoutDefaults ld = io::layout_defaults(d);
  if (ld.pred_fps > 0 && !r.pred_fps_given) r.pred_fps = ld.pred_fps;
  if (!ld.upper_face.empty() && r.upper_face == EvalRequest{}.upper_face) r.upper_face = ld.upper_face;
}

namespace {

/// The group of a prediction for the sample metrics: without samples a sequence's predictions are
/// its conditions (key: the id); with samples, the samples of one (sequence, condition) (key: the
/// file name without the sample part).
std::string sample_group_key(const io::PredictionFile& f, bool by_sample) {
  return by_sample && !f.condition.empty() ? f.id + "_condition_" + f.condition : f.id;
}

/// ProbTalk3D's evaluation.py splits 10 samples of a sequence into two halves of 5.
void check_probtalk3d_groups(const std::vector<io::PredictionFile>& scored, bool by_sample) {
  std::map<std::string, size_t> n;
  for (const auto& f : scored) ++n[sample_group_key(f, by_sample)];
  for (const auto& [key, count] : n)
    if (count != 10)
      throw InputError("--sample-metrics", "diversity_probtalk3d: ProbTalk3D's evaluation.py splits 10 samples of a "
                                           "sequence into two halves of 5; " + key + " has " + std::to_string(count) +
                                           " predictions");
}

/// The result JSON's "sample_metrics" block (--sample-metrics `names`): each group of `scored`
/// (the conditions of a sequence, or with `by_sample` the samples of a (sequence, condition)) read
/// again, aligned as eval aligns it and cut to the group's shortest; `lips` for MEE and CE.
nlohmann::json sample_metrics_json(const std::vector<std::string>& sample_names, const std::vector<io::PredictionFile>& scored,
                                   bool by_sample, const io::PredictionSet& ps, const Dataset& d,
                                   const PredictionConventions& conventions, const EvalRequest& a, int64_t V,
                                   const std::optional<Region>& sample_lips, const ProtocolPreset* protocol) {
  // Each sequence's predictions, aligned with its ground truth as eval aligns them, cut to the
  // shortest of the group (the peers' scripts need equally long samples).
  // Without samples a sequence's predictions are its conditions (key: the id); with samples, the
  // samples of one (sequence, condition) (key: the file name without the sample part).
  std::map<std::string, std::vector<const io::PredictionFile*>> groups;
  for (const auto& f : scored) groups[sample_group_key(f, by_sample)].push_back(&f);
  double div_sum = 0, mee_sum = 0, ce_sum = 0, pt_div_sum = 0;
  int64_t div_n = 0, frames_total = 0, pt_div_n = 0;
  auto wants = [&](const char* name) { return std::count(sample_names.begin(), sample_names.end(), name) > 0; };
  // FaceDiffuser's compute_diversity reads only the predictions (never the ground truth): under its
  // preset a sequence's predictions are cut to their shortest, not to the ground truth.
  const bool fd_script = protocol && protocol->diversity_without_gt;
  // ProbTalk3D's shuffles follow one another through the sequences (numpy's seeded generator).
  metrics::ProbTalk3dShuffle pt_shuffle;
  nlohmann::json per = nlohmann::json::object();
  for (const auto& [key, files] : groups) {
    const std::string& id = files.front()->id;
    const Sequence& s = d.sequences.at(id);
    auto t = d.templates.find(s.subject);
    const Template* tmpl = t != d.templates.end() ? &t->second : nullptr;
    std::vector<CheckedPrediction> loaded;
    std::vector<metrics::AlignedPair> aligned;
    for (const io::PredictionFile* f : files) loaded.push_back(load_checked_prediction(ps, *f, s, d.fps, tmpl, conventions, V));
    int64_t T = std::numeric_limits<int64_t>::max();
    for (const auto& p : loaded) {
      aligned.push_back(metrics::align_frames(p.vertices, p.fps > 0 ? p.fps : a.pred_fps, s.vertices, d.fps));
      T = std::min(T, aligned.back().gt.frames);
    }
    const size_t n = static_cast<size_t>(T * V * 3);
    std::vector<std::vector<float>> buf(aligned.size(), std::vector<float>(n));
    std::vector<float> gt(n);
    std::vector<const float*> ptrs;
    for (size_t i = 0; i < aligned.size(); ++i) {
      VertexArray v = aligned[i].pred;
      v.frames = T;
      v.copy_frames_to(buf[i].data());
      ptrs.push_back(buf[i].data());
    }
    VertexArray g = aligned.front().gt;
    g.frames = T;
    g.copy_frames_to(gt.data());
    nlohmann::json q = {{"predictions", files.size()}, {"frames", T}};
    if (by_sample) {
      q["sequence"] = id;
      if (!files.front()->condition.empty()) q["condition"] = files.front()->condition;
      std::vector<int64_t> ks;
      for (const io::PredictionFile* f : files) ks.push_back(f->sample);
      q["samples"] = ks;
    }
    if (files.size() >= 2 && wants("diversity_facediffuser")) {
      double dv = 0;
      if (fd_script) {
        int64_t Tp = std::numeric_limits<int64_t>::max();
        for (const auto& p : loaded) Tp = std::min(Tp, p.vertices.frames);
        std::vector<std::vector<float>> raw(loaded.size(), std::vector<float>(static_cast<size_t>(Tp * V * 3)));
        std::vector<const float*> raw_ptrs;
        for (size_t i = 0; i < loaded.size(); ++i) {
          VertexArray v = loaded[i].vertices;
          v.frames = Tp;
          v.copy_frames_to(raw[i].data());
          raw_ptrs.push_back(raw[i].data());
        }
        dv = metrics::diversity_m(raw_ptrs, Tp, V);
        q["diversity_facediffuser_frames"] = Tp;
      } else {
        dv = metrics::diversity_m(ptrs, T, V);
      }
      q["diversity_facediffuser"] = dv;
      div_sum += dv;
      ++div_n;
    }
    if (wants("diversity_probtalk3d")) {  // 10 predictions each: check_probtalk3d_groups
      const std::vector<size_t> order = pt_shuffle.next_order(files.size());
      const double dv = metrics::diversity_halves_m(ptrs, order, T, V);
      nlohmann::json halves = nlohmann::json::array();
      auto label = [&](size_t i) {
        return by_sample ? nlohmann::json(files[i]->sample) : nlohmann::json(files[i]->condition);
      };
      for (size_t i = 0; i < order.size() / 2; ++i) halves.push_back({label(order[i]), label(order[order.size() / 2 + i])});
      q["diversity_probtalk3d"] = dv;
      q["diversity_probtalk3d_pairs"] = halves;
      pt_div_sum += dv;
      ++pt_div_n;
    }
    if (sample_lips) {
      const metrics::MeeCe e = metrics::mee_ce(gt.data(), ptrs, T, V, sample_lips->indices);
      q["mee_probtalk3d"] = e.mee_sum_m2 / static_cast<double>(T);
      q["ce_probtalk3d"] = e.ce_sum_m2 / static_cast<double>(T);
      const io::PredictionFile& closest = *files[static_cast<size_t>(e.closest)];
      q["ce_closest"] = by_sample ? nlohmann::json(closest.sample) : nlohmann::json(closest.condition);
      mee_sum += e.mee_sum_m2;
      ce_sum += e.ce_sum_m2;
      frames_total += T;
    }
    per[key] = q;
  }
  nlohmann::json sample_json = nlohmann::json::object();
  const nlohmann::json fd_src = src(kFaceDiffuser, "evaluation/compute_objective_metrics.py", kFaceDiffuserCommit);
  const nlohmann::json pt_src = src(kProbTalk3D, "evaluation.py", kProbTalk3DCommit);
  for (const auto& n : sample_names) {
    nlohmann::json m;
    if (n == "diversity_facediffuser") {
      m = {{"value", div_n > 0 ? nlohmann::json(div_sum / static_cast<double>(div_n)) : nlohmann::json(nullptr)},
           {"unit", "m"}, {"better", "higher"}, {"aggregation", "mean_over_sequences_with_2_or_more_predictions"},
           {"sequences", div_n}, {"source", fd_src},
           {"description", "mean over pairs i < j of a sequence's predictions of mean over t, v of |P_i - P_j|"}};
      if (fd_script)
        m["alignment"] = "facediffuser preset: as compute_diversity, a sequence's predictions at their own rate cut "
                         "to the shortest of them (not to the ground truth)";
    } else if (n == "diversity_probtalk3d") {
      m = {{"value", pt_div_n > 0 ? nlohmann::json(pt_div_sum / static_cast<double>(pt_div_n)) : nlohmann::json(nullptr)},
           {"unit", "m"}, {"better", "higher"}, {"aggregation", "mean_over_sequences"}, {"sequences", pt_div_n},
           {"source", pt_src},
           {"shuffle", {{"generator", "numpy legacy MT19937 (np.random.seed by pl.seed_everything)"},
                        {"seed", metrics::ProbTalk3dShuffle::kSeed},
                        {"draws_before_each_shuffle", "12 np.random.uniform per sample (HuBERT base layer drop)"},
                        {"sequence_order", "the groups' keys, sorted"}}},
           {"description", "10 samples shuffled as np.random.shuffle after seed 1234, then the mean over the 5 pairs "
                           "(first half, second half) of mean over t, v of |P_a - P_b|"}};
    } else {
      const bool mee = n == "mee_probtalk3d";
      m = {{"value", (mee ? mee_sum : ce_sum) / static_cast<double>(frames_total)}, {"unit", "m^2"}, {"better", "lower"},
           {"aggregation", "pooled_frames"}, {"region", reports::region_json(*sample_lips)}, {"source", pt_src},
           {"description", mee ? "lve_codetalker of the mean of a sequence's predictions, pooled over all frames"
                               : "lve_codetalker of the prediction with the smallest summed LVE, pooled over all frames"}};
    }
    sample_json[n] = m;
  }
  sample_json["sequences"] = per;
  sample_json["alignment"] = "each prediction aligned as eval aligns it, then a sequence's predictions cut to the shortest";
  if (by_sample) sample_json["predictions"] = "the _sample_<k> files of each (sequence, condition)";
  return sample_json;
}

}  // namespace

namespace {

/// The `pred` block's "dtype" (the .npy files' numpy dtype, "mixed" with "dtypes" counting each) and
/// "rounded_to_float32": lipbench scores float32, so a wider dtype (float64, 32/64-bit integers) was
/// rounded on loading. Both null for stores and mesh folders (their readers convert to float32).
void add_dtype_provenance(nlohmann::json& pred, const io::PredictionSet& ps, const std::vector<io::PredictionFile>& files,
                          const std::vector<io::DType>& loaded) {
  std::map<std::string, int64_t> counts;
  bool wider = false, known = ps.kind == "folder";
  if (known)
    for (size_t i = 0; i < files.size(); ++i) {
      // The dtype the scorer's load read (no second open); a file it did not load is read again.
      const io::DType t = i < loaded.size() && loaded[i].kind != 0 ? loaded[i] : io::read_npy_header(files[i].path).dtype;
      ++counts[io::dtype_name(t)];
      wider = wider || t.itemsize > 4 || (t.kind != 'f' && t.itemsize >= 4);
    }
  if (!known || counts.empty()) {
    pred["dtype"] = nullptr;
    pred["rounded_to_float32"] = nullptr;
    return;
  }
  pred["dtype"] = counts.size() == 1 ? counts.begin()->first : std::string("mixed");
  if (counts.size() > 1) pred["dtypes"] = counts;
  pred["rounded_to_float32"] = wider;
}

/// Some sequence of `ps` has files of more than one condition.
bool several_conditions(const io::PredictionSet& ps) {
  return std::any_of(ps.by_id.begin(), ps.by_id.end(), [](const auto& kv) {
    return std::any_of(kv.second.begin(), kv.second.end(),
                       [&](const io::PredictionFile& f) { return f.condition != kv.second.front().condition; });
  });
}

}  // namespace

EvalRun evaluate_predictions(const EvalRequest& request) {
  if (request.protocol_force && request.protocol.empty())
    throw InputError("--protocol-force", "needs --protocol (the preset to insist on)");
  const ProtocolPreset* protocol = request.protocol.empty() ? nullptr : &protocol_preset(request.protocol);
  EvalRequest a = protocol ? apply_protocol(request, *protocol) : request;
  EvalRun run;
  io::LoadOptions lo;
  lo.data_fps = a.data_fps;
  lo.subject = a.subject;
  lo.verify_finite = false;  // the scorer checks the frames it uses (metrics/scoring_engine.cpp)
  Dataset d = io::load_dataset(a.data, lo);
  // What the layout implies when the flags (and the preset) leave it open (io::layout_defaults;
  // BIWI: 25 fps predictions, FDD on fdd.txt, no lip pair). Empty for the VOCASET layouts.
  apply_layout_defaults(a, d);
  const io::LayoutDefaults ld = io::layout_defaults(d);
  const int64_t V = d.sequences.empty() ? 0 : d.sequences.begin()->second.vertices.vertices;
  run.notes.push_back(format_string("data: %s (%s layout, %zu sequences, %lld vertices, %g fps)", a.data.c_str(),
                             d.layout.c_str(), d.sequences.size(), static_cast<long long>(V), d.fps));
  if (protocol) check_preset_fits(*protocol, d, a.protocol_force, run.warnings);

  std::vector<std::string> names = metrics::parse_metric_list(a.metrics);
  const bool all = a.metrics == "all";
  auto needs = [&](metrics::RegionKind region) {
    return std::any_of(names.begin(), names.end(),
                       [&](const std::string& n) { return metrics::metric_info(n).region == region; });
  };

  // ---- regions ----
  io::RegionSet rs;
  const auto region_files = io::parse_region_files(a.region_files);  // --region NAME=FILE
  if (!a.regions.empty()) {
    rs = io::read_regions(a.regions, V);
  } else if (!d.regions.empty()) {
    rs.regions = d.regions;
    rs.lip_pair = d.lip_pair;
    rs.source = d.regions_source;
    io::check_regions(rs, V);
  } else if (region_files.empty() && (needs(metrics::RegionKind::kLips) || needs(metrics::RegionKind::kUpperFace))) {
    throw InputError(a.data, "no regions file found beside the data (regions.json, masks.pkl); pass --regions "
                             "FLAME_masks.pkl|regions.json|index file, or --region NAME=FILE");
  }
  io::add_region_files(rs, region_files, V);
  // A preset names its regions; a folder that names them otherwise gets them with --region.
  auto check_named = [&](const std::vector<std::string>& parts) {
    for (const auto& n : parts)
      if (protocol && !rs.regions.count(n)) {
        std::string has;
        for (const auto& [k, r] : rs.regions) has += (has.empty() ? "" : ", ") + k;
        throw InputError(rs.source, "no region '" + n + "' (has: " + has + "), which protocol " + protocol->name +
                                        " reads; pass --region " + n + "=FILE (an index file such as lve.txt / fdd.txt)");
      }
  };
  reports::Provenance prov;
  std::optional<Region> lips, upper;
  if (needs(metrics::RegionKind::kLips)) {
    check_named({a.lips_region});
    lips = rs.at(a.lips_region);
    prov.regions["lips"] = reports::region_json(*lips);
  }
  if (needs(metrics::RegionKind::kUpperFace)) {
    std::vector<std::string> parts = split_commas(a.upper_face);
    bool have = std::all_of(parts.begin(), parts.end(), [&](const std::string& p) { return rs.regions.count(p) > 0; });
    if (have) {
      upper = io::region_union(rs, parts);
      prov.regions["upper_face"] = reports::region_json(*upper);
    } else if (all) {
      run.warnings.push_back("no upper-face regions '" + a.upper_face + "' in " + rs.source +
                             "; FDD metrics skipped (use --upper-face)");
      names.erase(std::remove_if(names.begin(), names.end(),
                                 [](const std::string& n) { return metrics::metric_info(n).region == metrics::RegionKind::kUpperFace; }),
                  names.end());
    } else {
      check_named(parts);
      upper = io::region_union(rs, parts);  // throws naming the missing region
    }
  }
  for (const auto& n : names) {
    const metrics::RegionKind r = metrics::metric_info(n).region;
    if (r == metrics::RegionKind::kLips || r == metrics::RegionKind::kUpperFace) prov.metric_region[n] = metrics::to_string(r);
  }

  // ---- lip distance source ----
  metrics::ScoreSettings settings;
  settings.metrics = names;
  if (lips) settings.lips = &lips->indices;
  if (upper) settings.upper_face = &upper->indices;
  if (needs(metrics::RegionKind::kLipPair) && all && ld.lip_pair_optional && a.lip_pair.empty() && a.landmarks.empty() &&
      !rs.lip_pair) {
    run.warnings.push_back("no lip pair is known for the " + d.layout + " mesh (V = " + std::to_string(V) +
                           "); lip_sync skipped (pass --lip-pair U,L or --landmarks)");
    names.erase(std::remove_if(names.begin(), names.end(),
                               [](const std::string& n) { return metrics::metric_info(n).region == metrics::RegionKind::kLipPair; }),
                names.end());
    settings.metrics = names;
  }
  if (needs(metrics::RegionKind::kLipPair)) {
    LipSource ls = resolve_lip_source(a, d, rs.lip_pair, rs.source, V);
    settings.lip_pair = ls.pair;
    settings.lip_landmarks = ls.landmarks;
    prov.lip_source = std::move(ls.provenance);
  }

  // ---- predictions ----
  const PredictionConventions conventions = prediction_conventions(a);
  io::PredictionSet ps = io::scan_predictions(a.pred, scan_options(a));
  // A preset whose script scores every condition (CodeTalker's test-B output: <id>_condition_<train
  // subject> for each training subject) takes several conditions without --condition as "all".
  std::string protocol_conditions;  // how the preset chose the conditions (protocol block)
  if (protocol && protocol->every_condition && a.condition.empty() && several_conditions(ps)) {
    a.condition = "all";
    protocol_conditions = "every condition of each sequence scored (no --condition given), each (sequence, condition) "
                          "file one item: LVE pooled over the frames of all files, FDD the mean over them";
    run.notes.push_back("note: protocol " + protocol->name + ": the predictions have several conditions per sequence; "
                        "every condition is scored (--condition NAME scores one)");
  }
  const bool all_conditions = a.condition == "all";
  if (a.sample < -1) throw InputError("--sample", "must be a sample number (0, 1, 2, ...), not " + std::to_string(a.sample));
  const bool one_sample = a.sample >= 0;
  std::vector<io::PredictionFile> chosen;
  std::set<std::string> conditions;
  if (all_conditions) {
    for (const auto& [id, files] : ps.by_id)
      for (const auto& f : files) {
        chosen.push_back(f);
        conditions.insert(f.condition);
      }
  } else {
    chosen = io::select_condition(ps, a.condition);
  }
  if (one_sample) chosen = io::select_sample(ps, chosen, a.sample);
  std::set<std::string> in_split;
  if (!a.split.empty())
    for (const auto& id : io::split_ids(d, a.split)) in_split.insert(id);
  std::vector<io::PredictionFile> scored;
  int outside_split = 0;
  std::set<std::string> unmatched;
  for (const auto& f : chosen) {
    if (!d.sequences.count(f.id)) {
      unmatched.insert(f.id);
      continue;
    }
    if (!a.split.empty() && !in_split.count(f.id)) {
      ++outside_split;
      continue;
    }
    scored.push_back(f);
  }
  run.unmatched.assign(unmatched.begin(), unmatched.end());
  if (scored.empty()) {
    if (!run.unmatched.empty() && outside_split == 0)
      throw InputError(a.pred, "none of its " + std::to_string(run.unmatched.size()) + " predictions has ground truth in " +
                                   a.data + " (e.g. '" + run.unmatched.front() + "')");
    throw InputError(a.pred, a.split.empty() ? "no predictions to score"
                                             : "no prediction belongs to split '" + a.split + "'");
  }
  if (outside_split > 0)
    run.notes.push_back("note: " + std::to_string(outside_split) + " predictions outside split '" + a.split + "' ignored");
  // _sample_<k> files among the scored: every sample is scored (each weighs the same) unless
  // --sample picked one; sample metrics read the samples of each (sequence, condition).
  const bool by_sample = !one_sample && std::any_of(scored.begin(), scored.end(), [](const io::PredictionFile& f) {
    return f.sample >= 0;
  });
  if (by_sample) {
    std::set<std::string> seqs;
    for (const auto& f : scored) seqs.insert(f.id);
    run.notes.push_back("note: " + std::to_string(scored.size()) + " predictions (_sample_<k> files) of " +
                        std::to_string(seqs.size()) + " sequences scored, each weighs the same (--sample K scores one)");
  }
  if (!run.unmatched.empty())
    run.warnings.push_back(std::to_string(run.unmatched.size()) + " predictions have no ground truth in " + a.data +
                           " and were not scored: " + join_comma(run.unmatched));
  if (!a.split.empty()) {
    std::set<std::string> have;
    for (const auto& f : scored) have.insert(f.id);
    for (const auto& id : in_split)
      if (!have.count(id)) run.missing.push_back(id);
    if (!run.missing.empty()) {
      run.warnings.push_back(std::to_string(run.missing.size()) + " ground-truth sequences of split '" + a.split +
                             "' have no prediction: " + join_comma(run.missing));
    }
  }
  // Without --split: the sequences the predictions should cover (the smallest split holding every
  // predicted sequence, else every sequence of the data), and a warning for those without one.
  nlohmann::json coverage_reference;
  if (a.split.empty()) {
    std::set<std::string> have;
    for (const auto& f : scored) have.insert(f.id);
    std::string ref_name;
    std::vector<std::string> ref;
    for (const auto& [name, members] : d.splits) {
      std::vector<std::string> ids = io::split_ids(d, name);
      if (ids.empty() || (!ref_name.empty() && ids.size() >= ref.size())) continue;
      const std::set<std::string> in(ids.begin(), ids.end());
      if (std::all_of(have.begin(), have.end(), [&](const std::string& id) { return in.count(id) > 0; })) {
        ref_name = name;
        ref = std::move(ids);
      }
    }
    if (ref_name.empty())
      for (const auto& [id, seq] : d.sequences) ref.push_back(id);
    std::vector<std::string> uncovered;
    for (const auto& id : ref)
      if (!have.count(id)) uncovered.push_back(id);
    const std::string of = ref_name.empty() ? "of " + a.data + " (no --split given, and they lie in no single split)"
                                            : "of split '" + ref_name + "' of " + a.data + " (no --split given)";
    if (!uncovered.empty()) {
      std::string list;
      for (size_t i = 0; i < uncovered.size() && i < 10; ++i) list += (i ? ", " : "") + uncovered[i];
      if (uncovered.size() > 10) list += ", ... (" + std::to_string(uncovered.size() - 10) + " more)";
      run.warnings.push_back("predictions cover " + std::to_string(ref.size() - uncovered.size()) + " of the " +
                             std::to_string(ref.size()) + " sequences " + of + ": " + std::to_string(uncovered.size()) +
                             " without a prediction: " + list + "; pass --split " + (ref_name.empty() ? "NAME" : ref_name) +
                             " to score a split and list what it misses");
    }
    coverage_reference = {{"reference", ref_name.empty() ? "all sequences" : "split '" + ref_name + "'"},
                          {"reference_split", ref_name.empty() ? nlohmann::json(nullptr) : nlohmann::json(ref_name)},
                          {"reference_sequences", ref.size()},
                          {"covered", ref.size() - uncovered.size()},
                          {"uncovered", uncovered}};
  }
  if (a.require_complete) {
    if (a.split.empty())
      throw InputError("--require-complete", "needs --split (the sequences that must all have a prediction)");
    if (!run.missing.empty())
      throw InputError("--require-complete", std::to_string(run.missing.size()) + " ground-truth sequences of split '" +
                                                 a.split + "' have no prediction in " + a.pred + ": " +
                                                 join_comma(run.missing));
    if (!run.unmatched.empty())
      throw InputError("--require-complete", std::to_string(run.unmatched.size()) + " predictions in " + a.pred +
                                                 " have no ground truth: " + join_comma(run.unmatched));
  }

  std::vector<metrics::EvalItem> items;
  std::vector<std::string> ids;
  ResampleLog resampled;  // the rates --pred-resample interpolated from (pred.resample)
  // Each scored file's dtype, as its load reads it with the header (pred.dtype); one slot per
  // item, so the scorer's threads never share one. Kind 0: not loaded (read again below).
  std::vector<io::DType> dtypes(scored.size(), io::DType{'|', 0, 0});
  for (const auto& f : scored) {
    io::DType* dtype_slot = &dtypes[items.size()];
    const Sequence& s = d.sequences.at(f.id);
    metrics::EvalItem it;
    it.id = f.id;
    it.subject = s.subject;
    if (all_conditions) it.condition = f.condition;
    it.sample = f.sample;
    it.gt = s.vertices;
    it.gt_source = s.source;
    it.pred_source = f.path;
    auto t = d.templates.find(s.subject);
    const Template* tmpl = t != d.templates.end() ? &t->second : nullptr;
    it.template_positions = tmpl && !tmpl->positions_f64.empty() ? tmpl->positions_f64.data() : nullptr;
    // Loaded, converted and sanity-checked (pipeline/prediction_checks.hpp); a memory-mapped file is
    // not scanned at load: the scorer copies the frames out and checks them (metrics/scoring_engine.cpp).
    it.load_pred = [&ps, f, V, &s, gt_fps = d.fps, tmpl, conventions, &resampled, dtype_slot] {
      CheckedPrediction p = load_checked_prediction(ps, f, s, gt_fps, tmpl, conventions, V, /*scan_finite=*/false);
      if (p.resampled_from > 0) resampled.add(p.resampled_from);
      *dtype_slot = p.dtype;
      return metrics::LoadedPrediction{std::move(p.vertices), p.fps};
    };
    if (needs(metrics::RegionKind::kUpperFace) && it.template_positions == nullptr && upper)
      throw InputError(a.data, "FDD needs the template of subject '" + s.subject + "' (templates.pkl / template mesh)");
    items.push_back(std::move(it));
    ids.push_back(f.id);
  }

  // Sample metrics are checked before the scoring work.
  std::vector<std::string> sample_names = split_commas(a.sample_metrics);
  std::optional<Region> sample_lips;
  for (const auto& n : sample_names) {
    if (n != "diversity_facediffuser" && n != "diversity_probtalk3d" && n != "mee_probtalk3d" && n != "ce_probtalk3d")
      throw InputError("--sample-metrics", "unknown sample metric '" + n +
                                               "' (valid: diversity_facediffuser, diversity_probtalk3d, mee_probtalk3d, "
                                               "ce_probtalk3d)");
    if (one_sample)
      throw InputError("--sample-metrics", "reads every sample of a sequence; it cannot be combined with --sample");
    if (!all_conditions && !by_sample)
      throw InputError("--sample-metrics", "needs --condition all, or _sample_<k> files (the several predictions of "
                                           "each sequence)");
    if ((n == "mee_probtalk3d" || n == "ce_probtalk3d") && !sample_lips) sample_lips = rs.at(a.lips_region);
    if (n == "diversity_probtalk3d") check_probtalk3d_groups(scored, by_sample);
  }

  metrics::EvalOptions eo;
  eo.gt_fps = d.fps;
  eo.pred_fps = a.pred_fps;
  eo.threads = a.threads > 0 ? a.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  eo.progress = a.progress;
  metrics::EvalOutcome out = metrics::score_items(items, settings, eo);
  run.warnings.insert(run.warnings.end(), out.warnings.begin(), out.warnings.end());

  nlohmann::json sample_json;
  if (!sample_names.empty())
    sample_json = sample_metrics_json(sample_names, scored, by_sample, ps, d, conventions, a, V, sample_lips, protocol);

  prov.command = a.command_line;
  prov.data = {{"path", a.data}, {"layout", d.layout}, {"fps", d.fps}, {"sha256", data_manifest_sha256(d, ids)},
               {"sha256_of", "manifest: file names + sizes + sequence ids + frame counts"}};
  // The prediction rate actually used: --pred-fps, or the store's own when it records one.
  std::set<double> rates;
  for (const auto& q : out.sequences) rates.insert(q.pred_fps);
  prov.pred = {{"path", a.pred},
               {"fps", rates.size() == 1 ? nlohmann::json(*rates.begin()) : nlohmann::json("per_sequence")},
               {"condition", a.condition.empty() ? nlohmann::json(nullptr) : nlohmann::json(a.condition)},
               {"kind", ps.kind},
               {"units", conventions.units},
               {"offsets", conventions.offsets},
               {"sanity_checks", conventions.checks}};
  if (auto rec = resample_record(resampled, d.fps); !rec.is_null()) {
    if (rates.size() == 1) prov.pred["fps"] = rec["from_fps"];  // the files' rate, not the interpolated one
    const std::string how = "pred interpolated linearly from " +
                            (rec["from_fps"].is_number() ? fps_text(rec["from_fps"].get<double>()) : "its rates") + " to " +
                            fps_text(d.fps) + " fps";
    out.alignment_policy = how + ", " + out.alignment_policy;  // the metrics' "alignment" and the summary say it
    run.notes.push_back("note: " + how + " (--pred-resample linear; recorded as pred.resample)");
    prov.pred["resample"] = std::move(rec);
  }
  add_dtype_provenance(prov.pred, ps, scored, dtypes);
  if (all_conditions) {
    prov.pred["conditions"] = conditions;
    prov.pred["condition_aggregation"] = "each (sequence, condition) pair is one item of the mean";
  }
  if (by_sample || one_sample) {
    std::set<int64_t> ks;
    for (const auto& f : scored)
      if (f.sample >= 0) ks.insert(f.sample);
    prov.pred["samples"] = ks;
    if (one_sample) prov.pred["sample"] = a.sample;
    else prov.pred["sample_aggregation"] = "each (sequence, condition, sample) is one item of the mean";
  }
  if (!a.split.empty()) prov.data["split"] = a.split;
  run.json = reports::result_json(out, prov);
  record_absolute_paths(run.json);  // data.abs_path, pred.abs_path: report finds them from any folder
  run.json["missing"] = run.missing;
  run.json["unmatched"] = run.unmatched;
  run.json["coverage"] = {{"split", a.split.empty() ? nlohmann::json(nullptr) : nlohmann::json(a.split)},
                          {"expected", a.split.empty() ? nlohmann::json(nullptr) : nlohmann::json(in_split.size())},
                          {"scored", out.sequences.size()},
                          {"missing", run.missing.size()},
                          {"unmatched", run.unmatched.size()}};
  if (!coverage_reference.is_null()) run.json["coverage"].update(coverage_reference);
  // Which model (and which Imitator code version) made the predictions, when `lipbench run` did
  // (pipeline/run_provenance.hpp); absent otherwise, so other methods' results are unchanged.
  // Per-file records (<file>.run.json) of the scored files are honoured (pipeline/run_provenance.hpp).
  std::vector<std::string> scored_paths;
  for (const auto& f : scored) scored_paths.push_back(f.path);
  if (auto pp = prediction_provenance(a.pred, scored_paths, &run.notes, &run.warnings))
    run.json["prediction_provenance"] = std::move(*pp);
  if (!sample_json.is_null()) run.json["sample_metrics"] = std::move(sample_json);
  if (!region_files.empty()) {  // --region: which file each named region came from
    nlohmann::json rf = nlohmann::json::object();
    for (const auto& [name, path] : region_files) rf[name] = path;
    run.json["region_files"] = rf;
  }
  if (protocol) {
    const ProtocolPreset& p = *protocol;
    // The rates and strides actually used, per sequence (the alignment text says what was done).
    std::vector<std::pair<double, std::pair<int64_t, int64_t>>> rates_done;
    for (const auto& q : out.sequences) {
      const int64_t ps_stride = q.gt_stride == 1 && q.pred_fps > d.fps ? metrics::integer_ratio(q.pred_fps / d.fps) : 1;
      rates_done.push_back({q.pred_fps, {q.gt_stride, std::max<int64_t>(1, ps_stride)}});
    }
    nlohmann::json regions = nlohmann::json::object();
    auto region_block = [&](const char* role, const std::optional<Region>& r, const std::string& region_names) {
      if (!r) return;
      nlohmann::json known = nlohmann::json::array();
      bool match = false;
      for (const auto& [kr, k] : p.known_regions)
        if (kr == role) {
          known.push_back({{"file", k.second}, {"sha256", k.first}});
          match = match || k.first == r->sha256();
        }
      regions[role] = {{"regions", region_names}, {"size", r->indices.size()}, {"sha256", r->sha256()}, {"known", known},
                       {"matches_known", known.empty() ? nlohmann::json(nullptr) : nlohmann::json(match)}};
      if (!known.empty() && !match) {
        std::string files;  // every known file of the role: the one the user meant may be any of them
        for (size_t i = 0; i < known.size(); ++i)
          files += (i == 0 ? "" : i + 1 == known.size() ? " or " : ", ") + known[i]["file"].get<std::string>();
        run.warnings.push_back("protocol " + p.name + ": region '" + region_names + "' (" + std::to_string(r->indices.size()) +
                               " vertices, sha256 " + r->sha256().substr(0, 12) + "...) is not the codebase's own (" +
                               files + "): values are not comparable with its tables");
      }
    };
    region_block("lips", lips, a.lips_region);
    region_block("upper_face", upper, a.upper_face);
    if (!region_files.empty())  // --region: the file(s) each role's regions came from
      for (auto* role : {"lips", "upper_face"}) {
        if (!regions.contains(role)) continue;
        nlohmann::json files = nlohmann::json::array();
        for (const auto& n : split_commas(regions[role]["regions"].get<std::string>()))
          if (rs.regions.count(n)) files.push_back(rs.regions.at(n).source);
        regions[role]["files"] = files;
      }
    nlohmann::json pj = {{"name", p.name},
                         {"summary", p.summary},
                         {"source", p.sources},
                         {"metrics", p.metrics},
                         {"regions", regions},
                         {"lip_source", prov.lip_source.is_null() ? nlohmann::json(nullptr) : prov.lip_source},
                         {"pred_fps", a.pred_fps},
                         {"data_fps", d.fps},
                         {"alignment", protocol_alignment_text(p, d.fps, rates_done)},
                         {"aggregation", p.aggregation},
                         {"flags", "--metrics, --lip-pair, --landmark-ids, --upper-face, --lips-region, --landmarks (unless "
                                   "the preset reads landmarks) and a different --pred-fps are refused with a protocol"}};
    if (!preset_fits(p, d.layout, d.fps)) {
      pj["forced"] = true;
      pj["made_for"] = p.made_for;
    }
    if (p.imitator_running_mean) {
      nlohmann::json rm = nlohmann::json::object();
      for (const auto& name : out.metrics) {
        std::vector<double> v;
        for (const auto& q : out.sequences) v.push_back(q.score.values.at(name));
        const RunningMeanAggregate r = imitator_running_mean(v);
        rm[name] = {{"in_sequence_order", r.in_order}, {"min_over_orders", r.min_over_orders},
                    {"max_over_orders", r.max_over_orders}};
      }
      pj["imitator_running_mean"] = rm;
      pj["imitator_running_mean_order"] = "in_sequence_order: the order of 'sequences' (sorted ids)";
    }
    if (!protocol_conditions.empty()) {
      // Per condition: the metrics aggregated over that condition's files as over all of them.
      std::map<std::string, std::vector<metrics::SequenceScore>> by_condition;
      for (const auto& q : out.sequences) by_condition[q.condition].push_back(q.score);
      nlohmann::json per = nlohmann::json::object();
      for (const auto& [c, scores] : by_condition) {
        nlohmann::json m = metrics::aggregate(scores, out.metrics);
        m["files"] = scores.size();
        per[c] = m;
      }
      nlohmann::json over_all = nlohmann::json::object();
      for (const auto& [name, v] : out.summary) over_all[name] = v;
      pj["conditions"] = per;
      pj["condition_aggregate"] = over_all;
      pj["condition_selection"] = protocol_conditions;
    }
    run.json["protocol"] = pj;
  }
  run.json["warnings"] = run.warnings;
  add_as_printed(run.json);  // metrics.<name>.as_printed with a protocol (pipeline/printed_scale.hpp)
  run.method = std::filesystem::path(a.pred).filename().string();
  if (run.method.empty()) run.method = std::filesystem::path(a.pred).parent_path().filename().string();
  run.outcome = std::move(out);
  return run;
}

io::ScanOptions scan_options(const std::string& sample_naming) {
  io::ScanOptions o;
  if (sample_naming == "facediffuser") o.facediffuser_samples = true;
  else if (sample_naming != "sample")
    throw InputError("--sample-naming", "unknown naming '" + sample_naming + "' (valid: sample, facediffuser)");
  return o;
}

std::vector<std::string> split_sequence_ids(const Dataset& d, const std::string& split, const std::string& data) {
  std::vector<std::string> ids;
  try {
    ids = io::split_ids(d, split);
  } catch (const InputError& e) {
    throw InputError("--split", e.what());
  }
  if (ids.empty()) throw InputError("--split", "split '" + split + "' of " + data + " has no sequences");
  return ids;
}

std::string prediction_name(const std::string& pred) {
  std::string p = pred;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  std::filesystem::path fp(p);
  std::string n = fp.extension() == ".h5" ? fp.stem().string() : fp.filename().string();
  return n.empty() ? "prediction" : n;
}

int64_t vertex_count(const Dataset& d) {
  if (d.sequences.empty()) throw InputError(d.path, "the data holds no sequences");
  return d.sequences.begin()->second.vertices.vertices;
}

}  // namespace lipbench::pipeline
