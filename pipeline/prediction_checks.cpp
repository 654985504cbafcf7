#include "pipeline/prediction_checks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "core/error.hpp"
#include "io/npy.hpp"
#include "metrics/alignment.hpp"
#include "preprocess/resample.hpp"

namespace lipbench::pipeline {
namespace {

std::string num(double v, const char* fmt = "%.3g") {
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

/// Centroid and RMS distance from it of one V×3 frame (double precision).
struct FrameShape {
  double centroid[3] = {0, 0, 0};
  double scale = 0;
};

FrameShape shape_of(const float* f, int64_t V) {
  FrameShape s;
  for (int64_t v = 0; v < V; ++v)
    for (int c = 0; c < 3; ++c) s.centroid[c] += f[3 * v + c];
  for (double& c : s.centroid) c /= static_cast<double>(V);
  double sum = 0;
  for (int64_t v = 0; v < V; ++v)
    for (int c = 0; c < 3; ++c) {
      const double d = f[3 * v + c] - s.centroid[c];
      sum += d * d;
    }
  s.scale = std::sqrt(sum / static_cast<double>(V));
  return s;
}

/// RMS over vertices of ‖a (+ t) − b‖ for one frame.
double rms_difference(const float* a, const float* b, const float* t, int64_t V) {
  double sum = 0;
  for (int64_t k = 0; k < 3 * V; ++k) {
    const double d = double(a[k]) + (t ? double(t[k]) : 0.0) - double(b[k]);
    sum += d * d;
  }
  return std::sqrt(sum / static_cast<double>(V));
}

/// Frames the ground truth (T_g at gt_fps) has at `fps`, when the rates are in an integer ratio.
double frames_at(int64_t gt_frames, double gt_fps, double fps) {
  if (const int64_t k = metrics::integer_ratio(gt_fps / fps); k >= 1)
    return static_cast<double>((gt_frames + k - 1) / k);  // gt[::k], as the alignment strides it
  return static_cast<double>(gt_frames) * fps / gt_fps;
}

void check_scale(const VertexArray& pred, const VertexArray& gt, const Template* tmpl, const PredictionConventions& c,
                 const std::string& file) {
  const int64_t V = pred.vertices;
  if (V < 3 || pred.frames == 0 || gt.frames == 0 || gt.vertices != V) return;
  const bool has_template = tmpl && tmpl->vertices == V && tmpl->positions.size() == static_cast<size_t>(3 * V);
  // A ground truth computed per sequence (3D MEAD's parameters) has no frame yet: its template,
  // the model's mean face, gives the scale.
  if (gt.data == nullptr && !has_template) return;
  const float* g0 = gt.data != nullptr ? gt.frame(0) : tmpl->positions.data();
  const FrameShape p = shape_of(pred.frame(0), V), g = shape_of(g0, V);
  if (!(g.scale > 0) || !std::isfinite(p.scale)) return;
  const double ratio = p.scale / g.scale;
  const std::string times = num(ratio, ratio >= 100 ? "%.0f" : "%.3g") + "× the ground truth's scale";  // 999×, not 1e+03×
  if (!c.offsets && c.units == "m" && has_template && gt.data != nullptr && ratio < 0.5) {
    const double plain = rms_difference(pred.frame(0), gt.frame(0), nullptr, V);
    const double plus = rms_difference(pred.frame(0), gt.frame(0), tmpl->positions.data(), V);
    if (plus * kOffsetsGain < plain)
      throw InputError(file, "looks like offsets from the template (" + times + ", and adding the template brings it from " +
                                 num(plain * 1000) + " mm to " + num(plus * 1000) +
                                 " mm of the ground truth): pass " + option_ref("pred_offsets"));
  }
  if (ratio >= kMillimetreLow && ratio <= kMillimetreHigh)
    throw InputError(file, "looks like millimetres (" + times + "); lipbench expects metres: pass " + option_ref("pred_units") + " mm");
  if (ratio >= kCentimetreLow && ratio < kMillimetreLow)
    throw InputError(file, "looks like centimetres (" + times + "); lipbench expects metres: pass " + option_ref("pred_units") + " cm");
  if (ratio > kScaleTolerance || ratio < 1.0 / kScaleTolerance)
    throw InputError(file, "its scale is " + times + " (RMS distance from the centroid, first frame; units " + c.units +
                               (c.offsets ? ", template added" : "") +
                               "): check " + option_ref("pred_units") + " m|cm|mm and " + option_ref("pred_offsets") + " (" + option_ref("no_sanity_checks") + " scores it anyway)");
}

void check_frame_rate(const VertexArray& pred, double pred_fps, const VertexArray& gt, double gt_fps,
                      const PredictionConventions& c, const std::string& file) {
  if (pred.frames < 4 || gt.frames < 4 || !(pred_fps > 0) || !(gt_fps > 0)) return;
  const double tp = static_cast<double>(pred.frames);
  auto fits = [&](double expected) { return std::abs(tp - expected) <= std::max(2.0, kFrameCountTolerance * expected); };
  const double expected = frames_at(gt.frames, gt_fps, pred_fps);
  if (fits(expected)) return;
  for (double cand : {gt_fps, 30.0, 60.0, 25.0, 50.0, 24.0}) {
    if (std::abs(cand - pred_fps) < 1e-9) continue;
    const double at = static_cast<double>(gt.frames) * cand / gt_fps;
    if (fits(at)) {
      const std::string have = "has " + std::to_string(pred.frames) + " frames, ";
      const std::string what = std::abs(cand - gt_fps) < 1e-9
                                   ? "as many as the ground truth has at " + num(gt_fps, "%g") + " fps"
                                   : "what the ground truth's " + std::to_string(gt.frames) + " frames at " +
                                         num(gt_fps, "%g") + " fps make at " + num(cand, "%g") + " fps (" +
                                         num(at, "%.0f") + ")";
      // The whole hint at once: a rate the ground truth's is no integer multiple of (30 on 25 fps
      // BIWI) also needs the interpolation, or the next run stops at the alignment.
      const std::string also = c.resample.empty() && needs_resampling(cand, gt_fps) ? " " + option_ref("pred_resample") + " linear" : "";
      throw InputError(file, have + what + "; at the prediction rate " + num(pred_fps, "%g") + " fps it would have ~" +
                                 num(expected, "%.0f") + ": try " + option_ref("pred_fps") + " " + num(cand, "%g") + also);
    }
  }
  // No common rate explains it, but the two cannot be the same utterance: a wrong --data-fps, a
  // prediction of another sentence, or one cut short.
  const double pred_s = tp / pred_fps, gt_s = static_cast<double>(gt.frames) / gt_fps;
  const double ratio = std::max(pred_s, gt_s) / std::min(pred_s, gt_s);
  if (ratio >= kDurationRatio)
    throw InputError(file, "has " + std::to_string(pred.frames) + " frames at " + num(pred_fps, "%g") + " fps (" +
                               num(pred_s, "%.2f") + " s), its ground truth " + std::to_string(gt.frames) +
                               " frames at " + num(gt_fps, "%g") + " fps (" + num(gt_s, "%.2f") + " s): the " +
                               (pred_s > gt_s ? "prediction" : "ground truth") + " lasts " + num(ratio, "%.2f") +
                               "× as long; check " + option_ref("pred_fps") + " and " + option_ref("data_fps") + " (" + option_ref("no_sanity_checks") + " scores it anyway)");
}

}  // namespace

PredictionConventions prediction_conventions(const PredictionFlags& flags) {
  PredictionConventions c;
  c.units = flags.units.empty() ? "m" : flags.units;
  if (c.units == "m") c.to_metres = 1.0;
  else if (c.units == "cm") c.to_metres = 0.01;
  else if (c.units == "mm") c.to_metres = 0.001;
  else throw OptionError("pred_units", "expected m, cm or mm, got '" + flags.units + "'");
  c.offsets = flags.offsets;
  c.fps = flags.fps;
  c.fps_given = flags.fps_given;
  c.checks = flags.sanity_checks;
  if (!flags.resample.empty() && flags.resample != "linear")
    throw OptionError("pred_resample", "expected linear, got '" + flags.resample + "'");
  c.resample = flags.resample;
  // (before the model is read: a wrong flag is said at once). A blendshape basis is in the user's
  // unit: --pred-units scales its vertices as a vertex file's.
  if (!flags.params.empty() && flags.params.rfind("blendshapes", 0) != 0 && (c.to_metres != 1.0 || c.offsets))
    throw OptionError("pred_params", "FLAME parameters give vertices in metres, not offsets: drop " +
                                         option_ref(c.offsets ? "pred_offsets" : "pred_units"));
  c.params = param_predictions(flags.params, flags.flame_model, flags.basis, flags.basis_channels);
  return c;
}

bool needs_resampling(double pred_fps, double gt_fps) noexcept {
  if (!(pred_fps > 0 && gt_fps > 0 && std::isfinite(pred_fps) && std::isfinite(gt_fps))) return false;
  return metrics::integer_ratio(gt_fps / pred_fps) < 1 && metrics::integer_ratio(pred_fps / gt_fps) < 1;
}

void ResampleLog::add(double from_fps) {
  std::lock_guard<std::mutex> lock(mutex_);
  from_.insert(from_fps);
}

std::set<double> ResampleLog::rates() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return from_;
}

nlohmann::json resample_record(const ResampleLog& log, double gt_fps) {
  const std::set<double> from = log.rates();
  if (from.empty()) return nullptr;
  return {{"method", "linear"},
          {"from_fps", from.size() == 1 ? nlohmann::json(*from.begin()) : nlohmann::json("per_sequence")},
          {"to_fps", gt_fps},
          {"sample_times", "prediction frame i at i / from_fps, output frame j at j / to_fps; each vertex coordinate "
                           "linearly interpolated in time between the two prediction frames around it"},
          {"length", "floor((T - 1) * to_fps / from_fps) + 1 frames: the output times within [0, (T - 1) / from_fps], "
                     "nothing extrapolated"}};
}

VertexArray converted_to_metres(const VertexArray& v, const PredictionConventions& c, const Template* tmpl) {
  if (c.to_metres == 1.0 && !c.offsets) return v;
  const size_t n = static_cast<size_t>(v.vertices) * 3;
  std::vector<float> buf(static_cast<size_t>(v.frames) * n);
  for (int64_t t = 0; t < v.frames; ++t) {
    const float* src = v.frame(t);
    float* dst = buf.data() + static_cast<size_t>(t) * n;
    for (size_t k = 0; k < n; ++k)
      dst[k] = static_cast<float>(double(src[k]) * c.to_metres + (c.offsets ? double(tmpl->positions[k]) : 0.0));
  }
  return VertexArray::from_vector(std::move(buf), v.frames, v.vertices);
}

void check_prediction(const VertexArray& pred, double pred_fps, const VertexArray& gt, double gt_fps,
                      const Template* tmpl, const PredictionConventions& c, const std::string& file) {
  if (!c.checks) return;
  check_scale(pred, gt, tmpl, c, file);
  check_frame_rate(pred, pred_fps, gt, gt_fps, c, file);
}

CheckedPrediction load_checked_prediction(const io::PredictionSet& ps, const io::PredictionFile& f, const Sequence& gt,
                                          double gt_fps, const Template* tmpl, const PredictionConventions& c,
                                          int64_t vertices, bool scan_finite) {
  const std::string name = f.path == ps.path ? ps.path + ":" + f.id : f.path;
  double file_fps = 0;
  CheckedPrediction out;
  if (c.params) {
    if (ps.kind == "h5" || f.meshes)
      throw InputError(name, "is not a FLAME parameter file (" + option_ref("pred_params") + " " + c.params->layout().spec +
                                 " reads " + c.params->extension() + " files)");
    if (vertices > 0 && c.params->vertex_count() != vertices)
      throw InputError(name, std::string(c.params->layout().name == "blendshapes" ? "its blendshape basis " : "its FLAME model ") +
                                 c.params->model_source() + " gives " + std::to_string(c.params->vertex_count()) +
                                 " vertices, but the ground truth has " + std::to_string(vertices) +
                                 ": the predictions are not on the data's topology");
    int64_t T = 0;
    std::vector<float> v = c.params->vertices(f.path, &T);
    out.vertices = VertexArray::from_vector(std::move(v), T, c.params->vertex_count());
  } else {
    out.vertices = io::load_prediction(ps, f, vertices, scan_finite, &file_fps, &out.dtype);
  }
  out.fps = c.fps;
  if (file_fps > 0) {
    if (c.fps_given && std::abs(file_fps - c.fps) > 1e-9)
      throw InputError(name, "the store records fps = " + num(file_fps, "%g") + " for this sequence, but " + option_ref("pred_fps") + " " +
                                 num(c.fps, "%g") + " was given: drop " + option_ref("pred_fps") + " or fix the store");
    out.fps = file_fps;
  }
  if (c.to_metres != 1.0 || c.offsets) {
    if (c.offsets && !(tmpl && tmpl->vertices == out.vertices.vertices))
      throw InputError(name, option_ref("pred_offsets") + " needs the template of subject '" + gt.subject + "' with " +
                                 std::to_string(out.vertices.vertices) + " vertices, and the data has none");
    out.vertices = converted_to_metres(out.vertices, c, tmpl);
  }
  if (!(std::isfinite(out.fps) && out.fps > 0))
    throw InputError(name, "its frame rate " + num(out.fps, "%g") + " (" + option_ref("pred_fps") + ") is not a positive number");
  check_prediction(out.vertices, out.fps, gt.vertices, gt_fps, tmpl, c, name);
  if (needs_resampling(out.fps, gt_fps)) {
    // The alignment strides (gt[::k] or pred[::k]); anything else is interpolated only on request,
    // since no paper's script does it (docs/METRICS.md "Step 1: frame alignment").
    if (c.resample != "linear")
      throw InputError(name, "is at " + num(out.fps, "%g") + " fps and its ground truth at " + num(gt_fps, "%g") +
                                 " fps: the rates are not in an integer ratio, so neither can be strided to the other; "
                                 "pass " + option_ref("pred_resample") + " linear to interpolate the prediction to " +
                                 num(gt_fps, "%g") + " fps (or fix " + option_ref("pred_fps") + ")");
    // Interpolation would smear a NaN over its neighbours: name the file's own frame first.
    io::check_finite_vertices(out.vertices, name);
    out.vertices = preprocess::resample_fps(out.vertices, out.fps, gt_fps);
    out.resampled_from = out.fps;
    out.fps = gt_fps;
    if (out.vertices.frames == 0) throw InputError(name, "has no frames to resample");
  }
  return out;
}

}  // namespace lipbench::pipeline
