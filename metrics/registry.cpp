#include "metrics/registry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "metrics/dtw_face.hpp"
#include "metrics/lip_sync.hpp"
#include "metrics/lve.hpp"
#include "metrics/mtm.hpp"

namespace lipbench::metrics {

namespace {

MetricValue value(double v) { return MetricValue{v, 0, 0}; }

// Each dialect's value from the accumulators (docs/METRICS.md defines them; the formulas are in
// the accumulators: vertex_error.hpp, lve.hpp, fdd.hpp, velocity.hpp, lip_sync.hpp).
MetricValue lip_sync_of(const SequenceTotals& t) {
  return value(lip_sync_curves_mm(*t.lip_distance_gt, *t.lip_distance_pred));
}
MetricValue lip_max_of(const SequenceTotals& t) { return value(t.errors.lip_max_mm); }
MetricValue l2_lip_of(const SequenceTotals& t) { return value(t.errors.l2_lip_mm); }
MetricValue l2_lip_imitator_of(const SequenceTotals& t) { return value(t.errors.l2_lip_imitator_mm); }
MetricValue l2_face_of(const SequenceTotals& t) { return value(t.errors.l2_face_mm); }
MetricValue lve_codetalker_of(const SequenceTotals& t) {
  const LveSums s{t.errors.lve_sum_m2, t.frames};
  return MetricValue{s.mean(), s.sum_m2, s.frames};
}
MetricValue lve_meshtalk_of(const SequenceTotals& t) {
  return value(t.meshtalk_sum_m / static_cast<double>(t.frames));
}
MetricValue fdd_codetalker_of(const SequenceTotals& t) { return value(t.fdd.fdd_codetalker_m2); }
MetricValue fdd_abs_of(const SequenceTotals& t) { return value(t.fdd.fdd_abs_m2); }
MetricValue mve_of(const SequenceTotals& t) { return value(t.errors.mve_m); }
// FaceDiffuser pools every frame of every sequence (its "Mean Vertex Error"): the sequence gives
// Σ_t mean_v e_tv and T; its own value is its mean, the same number as mve.
MetricValue mve_pooled_of(const SequenceTotals& t) {
  return MetricValue{t.errors.mve_m, t.errors.mve_sum_m, t.frames};
}
MetricValue velocity_error_of(const SequenceTotals& t) { return value(t.velocity_error_mm); }
// 3DiFACE's lip_sync_metric: per vertex the mean over xyz of the squared mm error, ‖e‖²·1e6 / 3;
// its maximum over the lips is the lip maximum of ‖e‖², which kLipErrors already sums over frames.
MetricValue lve_3diface_of(const SequenceTotals& t) {
  return value(t.errors.lve_sum_m2 * 1e6 / 3.0 / static_cast<double>(t.frames));
}
MetricValue dtw_face_3diface_of(const SequenceTotals& t) {
  return value(dtw_face_mm(t.gt_frames, t.frames, t.pred_frames, t.frames, t.vertices));
}
// 3DiFACE's lip_distance_metric: mean over t of d_G − d_P (signed: positive = the prediction opens less).
MetricValue lip_distance_bias_of(const SequenceTotals& t) {
  const std::vector<double>&g = *t.lip_distance_gt, &p = *t.lip_distance_pred;
  double s = 0;
  for (size_t i = 0; i < g.size(); ++i) s += g[i] - p[i];
  return value(s / static_cast<double>(g.size()));
}
MetricValue mtm_of(const SequenceTotals& t) {
  const std::optional<double> v = mtm_frames(*t.lip_distance_gt, *t.lip_distance_pred);
  if (!v) return MetricValue{std::numeric_limits<double>::quiet_NaN(), 0, 0};
  return MetricValue{*v, *v, 1};
}

std::vector<MetricDescriptor> make_table() {
  using A = Aggregation;
  using R = RegionKind;
  using B = Better;
  return {
      {"lip_sync", "mm", "imitator", A::kMeanOverSequences, R::kLipPair, B::kLower,
       "DTW_L1(d_G, d_P) / T_G of the lip distance curves d_t = |x_upper - x_lower| * 1000 (3DiFACE/Imitator)",
       kLipDistance, 1, lip_sync_of},
      {"lip_max", "mm", "imitator", A::kMeanOverSequences, R::kLips, B::kLower,
       "mean over t of max over v in L of |P - G| * 1000 (FaceFormer/Imitator lip vertex error, not squared)",
       kLipErrors, 1, lip_max_of},
      {"l2_lip", "mm", "imitator", A::kMeanOverSequences, R::kLips, B::kLower,
       "mean over t and v in L of |P - G| * 1000", kLipErrors, 1, l2_lip_of},
      {"l2_lip_imitator", "mm", "imitator", A::kMeanOverSequences, R::kLips, B::kLower,
       "sum over t, v in L of |P - G| * 1000 / (T * V), as Imitator's released code (= l2_lip * |L| / V)",
       kLipErrors, 1, l2_lip_imitator_of},
      {"l2_face", "mm", "imitator", A::kMeanOverSequences, R::kAllVertices, B::kLower,
       "mean over t and all V of |P - G| * 1000", kAllVertexErrors, 1, l2_face_of},
      {"lve_codetalker", "m^2", "codetalker", A::kPooledFrames, R::kLips, B::kLower,
       "max over v in L of |P - G|^2 per frame (squared, unscaled), mean over all frames of all sequences",
       kLipErrors, 1, lve_codetalker_of},
      {"lve_meshtalk", "m", "meshtalk", A::kMeanOverSequences, R::kLips, B::kLower,
       "mean over t of max over v in L of |P - G| after centring each frame's lip vertices on their mean",
       kMeshtalk, 1, lve_meshtalk_of},
      {"fdd_codetalker", "m^2", "codetalker", A::kMeanOverSequences, R::kUpperFace, B::kCloserToZero,
       "mean_v std_t |G - T|^2 - mean_v std_t |P - T|^2 over v in U (template T, ddof 0), signed", kFdd, 1,
       fdd_codetalker_of},
      {"fdd_abs", "m^2", "facediffuser", A::kMeanOverSequences, R::kUpperFace, B::kLower,
       "|fdd_codetalker| per sequence (ABS FDD)", kFdd, 1, fdd_abs_of},
      {"mve", "m", "facediffuser", A::kMeanOverSequences, R::kAllVertices, B::kLower,
       "mean over t and all V of |P - G|, meters", kAllVertexErrors, 1, mve_of},
      {"mve_pooled", "m", "facediffuser", A::kPooledFrames, R::kAllVertices, B::kLower,
       "mean over all frames of all sequences and all V of |P - G|, meters (FaceDiffuser's printed MVE)",
       kAllVertexErrors, 1, mve_pooled_of},
      {"velocity_error", "mm/frame", "lipbench", A::kMeanOverSequences, R::kAllVertices, B::kLower,
       "mean over t >= 1 and all V of |(P_t - P_t-1) - (G_t - G_t-1)| * 1000, per frame at the aligned rate",
       kVelocity, 2, velocity_error_of},
      // Not in "all" (in_all = false): named with --metrics, or chosen by a protocol.
      {"lve_3diface", "mm^2", "3diface", A::kMeanOverSequences, R::kLips, B::kLower,
       "mean over t of max over v in L of the mean over xyz of ((P - G) * 1000)^2 (3DiFACE lip_sync_metric, = |P - G|^2 * 1e6 / 3)",
       kLipErrors, 1, lve_3diface_of, false},
      {"dtw_face_3diface", "mm", "3diface", A::kMeanOverSequences, R::kAllVertices, B::kLower,
       "DTW of the whole-face frames with the L1 distance over all V and xyz, mm, divided by T_G and by V (3DiFACE compute_dtw_full_seq)",
       kFrames, 1, dtw_face_3diface_of, false},
      {"lip_distance_bias", "mm", "3diface", A::kMeanOverSequences, R::kLipPair, B::kCloserToZero,
       "mean over t of d_G - d_P of the lip distance curves, signed (3DiFACE lip_distance_metric)",
       kLipDistance, 1, lip_distance_bias_of, false},
      {"mtm", "frames", "perceptual", A::kMeanOverDefinedSequences, R::kLipPair, B::kLower,
       "mean |i - j| of matching extrema of the smoothed lip distance curves after derivative DTW (Perceptual-3D-Talking-Head MTM)",
       kLipDistance, 1, mtm_of, false},
  };
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

}  // namespace

const char* to_string(RegionKind r) noexcept {
  switch (r) {
    case RegionKind::kLips: return "lips";
    case RegionKind::kAllVertices: return "all_vertices";
    case RegionKind::kUpperFace: return "upper_face";
    case RegionKind::kLipPair: return "lip_pair";
  }
  return "?";
}

const char* to_string(Aggregation a) noexcept {
  switch (a) {
    case Aggregation::kMeanOverSequences: return "mean_over_sequences";
    case Aggregation::kPooledFrames: return "pooled_frames";
    case Aggregation::kMeanOverDefinedSequences: return "mean_over_sequences_with_a_value";
  }
  return "?";
}

const char* to_string(Better b) noexcept { return b == Better::kCloserToZero ? "closer_to_zero" : "lower"; }

const std::vector<MetricDescriptor>& metric_table() {
  static const std::vector<MetricDescriptor> table = make_table();
  return table;
}

std::string metric_names_text() {
  std::string s;
  for (const MetricDescriptor& m : metric_table()) s += (s.empty() ? "" : ", ") + m.name;
  return s;
}

const MetricDescriptor& metric_info(const std::string& name) {
  for (const MetricDescriptor& m : metric_table())
    if (m.name == name) return m;
  throw OptionError("metrics", "unknown metric '" + name + "' (valid: " + metric_names_text() + ")");
}

bool metric_reads(const std::string& name, RegionKind r) { return metric_info(name).region == r; }

std::vector<std::string> parse_metric_list(const std::string& spec) {
  const std::string all = trim(spec);
  if (all.empty()) throw OptionError("metrics", "empty metric list (use 'all' or names: " + metric_names_text() + ")");
  std::vector<std::string> out;
  if (all == "all") {
    for (const MetricDescriptor& m : metric_table())
      if (m.in_all) out.push_back(m.name);
    return out;
  }
  size_t start = 0;
  while (true) {
    const size_t comma = all.find(',', start);
    const std::string item = trim(all.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (item.empty()) throw OptionError("metrics", "empty name in metric list '" + spec + "'");
    const MetricDescriptor& m = metric_info(item);
    if (std::find(out.begin(), out.end(), m.name) == out.end()) out.push_back(m.name);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

}  // namespace lipbench::metrics
