#include "pipeline/plot_data.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/dataset_loader.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "io/predictions.hpp"
#include "io/regions.hpp"
#include "metrics/alignment.hpp"
#include "metrics/dtw.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/lip_sync.hpp"
#include "metrics/vertex_error.hpp"
#include "metrics/per_vertex_error.hpp"
#include "pipeline/prediction_checks.hpp"

namespace lipbench::pipeline {

const std::string& plot_condition(const EvalRequest& a, const std::string& pred) {
  auto it = a.plot_conditions.find(pred);
  return it != a.plot_conditions.end() ? it->second : a.condition;
}

const Sequence& find_sequence(const Dataset& d, const std::string& id) {
  auto it = d.sequences.find(id);
  if (it != d.sequences.end()) return it->second;
  std::string some;
  int k = 0;
  for (const auto& [sid, s] : d.sequences) {
    if (k++ == 5) {
      some += ", ...";
      break;
    }
    some += (k > 1 ? ", " : "") + sid;
  }
  throw OptionError("sequence", "no sequence '" + id + "' in " + d.path + " (it has " + some + ")");
}

namespace {

const Template* template_of(const Dataset& d, const std::string& subject) {
  auto t = d.templates.find(subject);
  return t != d.templates.end() ? &t->second : nullptr;
}

/// The prediction file of `id` in `pred`. \throw InputError when there is none
io::PredictionFile prediction_for(const io::PredictionSet& ps, const std::string& condition, int64_t sample,
                                  const std::string& id) {
  for (const auto& f : io::select_predictions(ps, condition, sample))
    if (f.id == id) return f;
  throw InputError(ps.path, "no prediction for sequence '" + id + "'");
}

/// Non-finite values in a curve come from NaN/Inf vertices of the frames used.
void check_curve(const std::vector<double>& c, const std::string& file, int64_t stride, const char* what) {
  for (size_t t = 0; t < c.size(); ++t)
    if (!std::isfinite(c[t]))
      throw FormatError(file, std::string("non-finite lip vertex in ") + what + " frame " +
                                  std::to_string(static_cast<int64_t>(t) * stride));
}

}  // namespace

namespace {

namespace fs = std::filesystem;

using CurveFn = std::function<std::vector<double>(const VertexArray&)>;

/// The lip distance (mm) of every frame, with the lip pair / landmarks resolved exactly as eval
/// resolves them (--landmarks, --lip-pair, the regions file's lip_pair, FLAME's default).
CurveFn lip_curve(const EvalRequest& a, const Dataset& d, int64_t V) {
  std::optional<LipPair> rpair;
  std::string rsource;
  if (!a.regions.empty()) {
    io::RegionSet rs = io::read_regions(a.regions, V);
    rpair = rs.lip_pair;
    rsource = rs.source;
  } else if (!d.regions.empty()) {
    rpair = d.lip_pair;
    rsource = d.regions_source;
  }
  EvalRequest named = a;
  if (named.data.empty()) named.data = d.path;  // messages name the file the vertices come from
  LipSource ls = resolve_lip_source(named, d, rpair, rsource, V);
  return [ls](const VertexArray& x) {
    return ls.landmarks ? metrics::lip_distance_mm(x, ls.landmarks->first, ls.landmarks->second)
                        : metrics::lip_distance_mm(x, *ls.pair);
  };
}

/// One .npy file as a prediction set of sequence `id`; its path is the file's folder, not the
/// file, so that messages name the file itself.
std::pair<io::PredictionSet, io::PredictionFile> single_file(const std::string& npy, const std::string& id) {
  io::PredictionSet ps;
  ps.path = fs::path(npy).parent_path().string();
  ps.kind = "file";
  io::PredictionFile f{id, "", npy};
  ps.by_id[id].push_back(f);
  return {ps, f};
}

/// The prediction of sequence `id` in `pred`: the file itself when `pred` is one .npy file, else
/// the folder's or store's file of that sequence.
std::pair<io::PredictionSet, io::PredictionFile> prediction_of(const EvalRequest& a, const std::string& pred,
                                                               const std::string& id) {
  if (is_prediction_file(pred)) return single_file(pred, id);
  io::PredictionSet ps = io::scan_predictions(pred, scan_options(a));
  io::PredictionFile f = prediction_for(ps, plot_condition(a, pred), a.sample, id);
  return {ps, f};
}

/// The legend name of a prediction: the folder's name, the store's stem, or the .npy file's stem.
std::string legend_name(const std::string& pred) {
  return is_prediction_file(pred) ? fs::path(pred).stem().string() : prediction_name(pred);
}

}  // namespace

bool is_prediction_file(const std::string& pred) {
  std::error_code ec;
  return lower_extension(pred) == ".npy" && fs::is_regular_file(pred, ec);
}

Dataset ground_truth_file(const std::string& npy, const std::string& id, double fps) {
  if (!(fps > 0) || !std::isfinite(fps)) throw OptionError("data_fps", "frame rate must be positive");
  std::error_code ec;
  if (!fs::is_regular_file(npy, ec)) throw InputError(npy, "ground truth not found (" + option_ref("gt") + ")");
  Dataset d;
  d.path = npy;
  d.layout = "file";
  d.fps = fps;
  Sequence s;
  s.id = id;
  s.fps = fps;
  s.vertices = io::load_vertices_npy(npy, 0, /*scan_finite=*/false);  // the frames used are checked as the curve is computed
  s.source = npy;
  d.sequences.emplace(id, std::move(s));
  return d;
}

reports::LipDistanceCurves lip_distance_curves(const EvalRequest& a, const Dataset& d, const std::vector<std::string>& preds,
                                               const std::vector<std::string>& names, const std::string& sequence,
                                               bool dtw) {
  if (preds.empty()) throw OptionError("pred", "give at least one prediction folder or store");
  if (!names.empty() && names.size() != preds.size())
    throw OptionError("names", std::to_string(names.size()) + " names for " + std::to_string(preds.size()) + " predictions");
  const int64_t V = vertex_count(d);
  const CurveFn curve = lip_curve(a, d, V);
  const Sequence& s = find_sequence(d, sequence);
  const PredictionConventions conv = prediction_conventions(a);

  reports::LipDistanceCurves c;
  c.sequence = sequence;
  std::vector<double> first_gt;
  for (size_t k = 0; k < preds.size(); ++k) {
    const auto [ps, f] = prediction_of(a, preds[k], sequence);
    const CheckedPrediction p = load_checked_prediction(ps, f, s, d.fps, template_of(d, s.subject), conv, V);
    metrics::AlignedPair al = metrics::align_frames(p.vertices, p.fps, s.vertices, d.fps);
    std::vector<double> g = curve(al.gt), q = curve(al.pred);
    check_curve(g, s.source, al.gt_stride, "ground-truth");
    check_curve(q, f.path, al.pred_stride, "predicted");
    c.fps = al.fps;
    if (k == 0) first_gt = g;
    if (g.size() > c.gt.size()) c.gt = g;
    c.methods.emplace_back(names.empty() ? legend_name(preds[k]) : names[k], std::move(q));
  }
  if (dtw) {
    const auto& q = c.methods.front().second;
    c.dtw_path = metrics::dtw_path(first_gt.data(), first_gt.size(), q.data(), q.size()).path;
  }
  return c;
}

reports::LipDistanceCurves prediction_lip_curves(const EvalRequest& a, const std::vector<std::string>& preds,
                                                 const std::vector<std::string>& names, const std::string& title) {
  if (preds.empty()) throw OptionError("pred", "give at least one prediction file");
  if (!names.empty() && names.size() != preds.size())
    throw OptionError("names", std::to_string(names.size()) + " names for " + std::to_string(preds.size()) + " predictions");
  for (const auto& p : preds)
    if (!is_prediction_file(p))
      throw InputError(p, "without ground truth only single .npy predictions can be drawn; for a folder or store give " +
                          option_ref("data") + " and " + option_ref("sequence"));
  if (a.pred_offsets) throw OptionError("pred_offsets", "needs the subject's template: give " + option_ref("data") + " and " + option_ref("sequence"));
  PredictionConventions conv = prediction_conventions(a);
  conv.checks = false;  // the sanity checks compare with the ground truth, and there is none
  reports::LipDistanceCurves c;
  c.sequence = title;
  c.fps = conv.fps;
  CurveFn curve;
  int64_t V = 0;
  for (size_t k = 0; k < preds.size(); ++k) {
    const auto [ps, f] = single_file(preds[k], title);
    Sequence none;
    none.id = title;
    const CheckedPrediction p = load_checked_prediction(ps, f, none, conv.fps, nullptr, conv, V);
    if (k == 0) {
      V = p.vertices.vertices;
      Dataset d;  // the lip source of a mesh known only by its vertex count
      d.path = preds[k];
      curve = lip_curve(a, d, V);
    }
    std::vector<double> q = curve(p.vertices);
    check_curve(q, f.path, 1, "predicted");
    c.methods.emplace_back(names.empty() ? legend_name(preds[k]) : names[k], std::move(q));
  }
  return c;
}

reports::Heatmap error_heatmap(const EvalRequest& a, const Dataset& d, const std::string& pred, const std::string& subject,
                               const std::string& sequence, const std::set<std::string>* only) {
  const int64_t V = vertex_count(d);
  auto t = d.templates.find(subject);
  if (t == d.templates.end()) {
    std::string have;
    for (const auto& [name, tm] : d.templates) have += (have.empty() ? "" : ", ") + name;
    throw OptionError("subject", "no template for subject '" + subject + "' in " + d.path +
                                      (have.empty() ? " (the data has no templates)" : " (templates: " + have + ")"));
  }
  std::vector<std::array<int32_t, 3>> faces = d.faces;
  if (!a.mesh.empty()) faces = io::read_mesh(a.mesh).faces;
  if (faces.empty()) throw InputError(d.path, "the heat map needs mesh faces and the data has none: pass " + option_ref("mesh"));

  io::PredictionSet ps = io::scan_predictions(pred, scan_options(a));
  const PredictionConventions conv = prediction_conventions(a);
  std::vector<double> sum(static_cast<size_t>(V), 0.0);
  int64_t frames = 0;
  int used = 0;
  for (const auto& f : io::select_predictions(ps, plot_condition(a, pred), a.sample)) {
    auto it = d.sequences.find(f.id);
    if (it == d.sequences.end() || it->second.subject != subject) continue;
    if (!sequence.empty() && f.id != sequence) continue;
    if (only && !only->count(f.id)) continue;
    const CheckedPrediction p = load_checked_prediction(ps, f, it->second, d.fps, &t->second, conv, V);
    metrics::AlignedPair al = metrics::align_frames(p.vertices, p.fps, it->second.vertices, d.fps);
    std::vector<double> e = metrics::mean_vertex_error_mm(al.pred, al.gt);
    for (size_t v = 0; v < e.size(); ++v) {
      if (!std::isfinite(e[v]))
        throw FormatError(it->second.source, "non-finite vertex data in the frames compared with " + f.path);
      sum[v] += e[v] * static_cast<double>(al.gt.frames);
    }
    frames += al.gt.frames;
    ++used;
  }
  if (used == 0)
    throw InputError(pred, "no prediction of subject '" + subject + "'" +
                               (sequence.empty() ? std::string() : " for sequence '" + sequence + "'"));
  reports::Heatmap h;
  h.positions = t->second.positions;
  h.faces = std::move(faces);
  h.values.resize(sum.size());
  for (size_t v = 0; v < sum.size(); ++v) h.values[v] = sum[v] / static_cast<double>(frames);
  h.title = prediction_name(pred) + ": mean L2 error, " + subject + " (" + std::to_string(used) + " sequences, " +
            std::to_string(frames) + " frames)";
  return h;
}

Dataset load_for_plot(EvalRequest& a, bool audio) {
  io::LoadOptions lo;
  lo.load_audio = audio;
  lo.data_fps = a.data_fps;
  lo.subject = a.subject;
  lo.verify_finite = false;  // the frames used are checked as the curves are computed
  Dataset d = io::load_dataset(a.data, lo);
  apply_layout_defaults(a, d);
  return d;
}

/// time_s,ground_truth,<method>... with full double precision; a curve shorter than the longest
/// leaves its cells empty.
std::string curves_csv(const reports::LipDistanceCurves& c) {
  const bool gt = !c.gt.empty();  // no ground truth (a prediction drawn alone): no column for it
  std::string s = gt ? "time_s,ground_truth" : "time_s";
  size_t n = c.gt.size();
  for (const auto& [name, q] : c.methods) {
    s += "," + name;
    n = std::max(n, q.size());
  }
  s += "\n";
  char buf[64];
  auto num = [&](double v) {
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return std::string(buf);
  };
  for (size_t t = 0; t < n; ++t) {
    s += num(static_cast<double>(t) / c.fps);
    if (gt) s += "," + (t < c.gt.size() ? num(c.gt[t]) : "");
    for (const auto& [name, q] : c.methods) s += "," + (t < q.size() ? num(q[t]) : "");
    s += "\n";
  }
  return s;
}


namespace {
std::string mm2(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", x);
  return b;
}
}  // namespace

reports::SideBySideVideo video_frames(const EvalRequest& a, const Dataset& d, const std::string& pred,
                                      const std::string& sequence, const std::string& label, VideoExtras* extras) {
  const int64_t V = vertex_count(d);
  const Sequence& s = find_sequence(d, sequence);
  std::vector<std::array<int32_t, 3>> faces = d.faces;
  if (!a.mesh.empty()) faces = io::read_mesh(a.mesh).faces;
  if (faces.empty()) throw InputError(d.path, "the video needs mesh faces and the data has none: pass " + option_ref("mesh"));
  io::PredictionSet ps = io::scan_predictions(pred, scan_options(a));
  io::PredictionFile f = prediction_for(ps, plot_condition(a, pred), a.sample, sequence);
  const CheckedPrediction p = load_checked_prediction(ps, f, s, d.fps, template_of(d, s.subject), prediction_conventions(a), V);
  metrics::AlignedPair al = metrics::align_frames(p.vertices, p.fps, s.vertices, d.fps);
  if (al.gt.frames == 0) throw FormatError(f.path, "no frames to compare after alignment");
  reports::SideBySideVideo v;
  v.frames = al.gt.frames;
  v.vertices = V;
  v.left = al.gt.to_vector();
  v.right = al.pred.to_vector();
  v.faces = std::move(faces);
  v.right_label = label.empty() ? prediction_name(pred) : label;
  v.frames_fps = al.fps;
  VideoExtras x;

  // The heat-map panel: every vertex's ‖P − G‖ per frame, by the metrics' per-frame kernel.
  const auto T = static_cast<size_t>(v.frames), nv = static_cast<size_t>(V);
  v.errors.resize(T * nv);
  std::vector<double> sq(nv);
  double emax = 0;
  for (size_t t = 0; t < T; ++t) {
    metrics::frame_error_stats(al.pred.frame(static_cast<int64_t>(t)), al.gt.frame(static_cast<int64_t>(t)), V, nullptr,
                               0, /*all_vertices=*/true, sq.data());
    for (size_t k = 0; k < nv; ++k) {
      const double e = std::sqrt(sq[k]) * 1000.0;
      if (!std::isfinite(e))
        throw FormatError(s.source, "non-finite vertex data in frame " + std::to_string(t) + " compared with " + f.path);
      v.errors[t * nv + k] = static_cast<float>(e);
      emax = std::max(emax, e);
    }
  }
  v.error_max = emax > 0 ? emax : 1.0;

  // The strip and lip_sync: the lip distance curves as `plot lip-distance` and eval compute them;
  // a mesh with no known lip pair gets no strip (said in x.missing).
  std::string title = sequence + "    " + v.right_label;
  try {
    const CurveFn curve = lip_curve(a, d, V);
    v.curve_left = curve(al.gt);
    v.curve_right = curve(al.pred);
    check_curve(v.curve_left, s.source, al.gt_stride, "ground-truth");
    check_curve(v.curve_right, f.path, al.pred_stride, "predicted");
    x.lip_sync_mm = metrics::lip_sync_curves_mm(v.curve_left, v.curve_right);
  } catch (const InputError& e) {
    v.curve_left.clear();
    v.curve_right.clear();
    v.panels.curves = false;
    x.missing.push_back("no lip distance strip and no lip_sync (" + e.marked_reason() + ")");
  }
  // lip_max over the lip region eval reads (--lips-region of --regions or the data's regions).
  std::optional<Region> lips;
  if (!a.regions.empty()) {
    io::RegionSet rs = io::read_regions(a.regions, V);
    if (rs.regions.count(a.lips_region)) lips = rs.regions.at(a.lips_region);
  } else if (d.regions.count(a.lips_region)) {
    lips = d.regions.at(a.lips_region);
  }
  if (lips && !lips->indices.empty()) {
    x.lip_max_mm = metrics::vertex_errors(al.pred, al.gt, lips->indices).lip_max_mm;
    title += "    lip_max " + mm2(*x.lip_max_mm) + " mm";
  } else {
    x.missing.push_back("no lip_max (no region '" + a.lips_region + "' in the data or " + option_ref("regions") + ")");
  }
  if (x.lip_sync_mm) title += "    lip_sync " + mm2(*x.lip_sync_mm) + " mm";
  v.title = title;
  if (extras) *extras = std::move(x);
  return v;
}

}  // namespace lipbench::pipeline
