// `lipbench plot lip-distance | heatmap | video`: lip distance over time for one sequence (ground
// truth and one or more methods), the per-vertex error on the template mesh, and a side-by-side
// video of ground truth and prediction, rendered with VTK.
#include "cli/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include "cli/commands.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/dataset.hpp"
#include "io/mesh.hpp"
#include "io/predictions.hpp"
#include "io/regions.hpp"
#include "metrics/alignment.hpp"
#include "metrics/dtw.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/per_vertex_error.hpp"
#include "reports/headless.hpp"
#include "reports/video.hpp"

namespace lipbench::cli {

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i <= s.size()) {
    size_t j = s.find(',', i);
    if (j == std::string::npos) j = s.size();
    std::string t = s.substr(i, j - i);
    if (!t.empty()) out.push_back(t);
    i = j + 1;
  }
  return out;
}

std::string prediction_name(const std::string& pred) {
  std::string p = pred;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  std::filesystem::path fp(p);
  std::string n = fp.extension() == ".h5" ? fp.stem().string() : fp.filename().string();
  return n.empty() ? "prediction" : n;
}

namespace {

int64_t vertex_count(const Dataset& d) {
  if (d.sequences.empty()) throw InputError(d.path, "the data holds no sequences");
  return d.sequences.begin()->second.vertices.vertices;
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
  throw InputError("--sequence", "no sequence '" + id + "' in " + d.path + " (it has " + some + ")");
}

/// The prediction file of `id` in `pred`. \throw InputError when there is none
io::PredictionFile prediction_for(const io::PredictionSet& ps, const std::string& condition, const std::string& id) {
  for (const auto& f : io::select_predictions(ps, condition))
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

reports::LipDistanceCurves lip_distance_curves(const EvalArgs& a, const Dataset& d, const std::vector<std::string>& preds,
                                               const std::vector<std::string>& names, const std::string& sequence,
                                               bool dtw) {
  if (preds.empty()) throw InputError("--pred", "give at least one prediction folder or store");
  if (!names.empty() && names.size() != preds.size())
    throw InputError("--names", std::to_string(names.size()) + " names for " + std::to_string(preds.size()) + " predictions");
  const int64_t V = vertex_count(d);
  // The regions file's lip_pair, resolved exactly as eval does.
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
  LipSource ls = resolve_lip_source(a, d, rpair, rsource, V);
  auto curve = [&](const VertexArray& x) {
    return ls.landmarks ? metrics::lip_distance_mm(x, ls.landmarks->first, ls.landmarks->second)
                        : metrics::lip_distance_mm(x, *ls.pair);
  };
  const Sequence& s = find_sequence(d, sequence);

  reports::LipDistanceCurves c;
  c.sequence = sequence;
  std::vector<double> first_gt;
  for (size_t k = 0; k < preds.size(); ++k) {
    io::PredictionSet ps = io::scan_predictions(preds[k]);
    io::PredictionFile f = prediction_for(ps, a.condition, sequence);
    VertexArray p = io::load_prediction(ps, f, V);
    metrics::AlignedPair al = metrics::align_frames(p, a.pred_fps, s.vertices, d.fps);
    std::vector<double> g = curve(al.gt), q = curve(al.pred);
    check_curve(g, s.source, al.gt_stride, "ground-truth");
    check_curve(q, f.path, al.pred_stride, "predicted");
    c.fps = al.fps;
    if (k == 0) first_gt = g;
    if (g.size() > c.gt.size()) c.gt = g;
    c.methods.emplace_back(names.empty() ? prediction_name(preds[k]) : names[k], std::move(q));
  }
  if (dtw) {
    const auto& q = c.methods.front().second;
    c.dtw_path = metrics::dtw_path(first_gt.data(), first_gt.size(), q.data(), q.size()).path;
  }
  return c;
}

reports::Heatmap error_heatmap(const EvalArgs& a, const Dataset& d, const std::string& pred, const std::string& subject,
                               const std::string& sequence) {
  const int64_t V = vertex_count(d);
  auto t = d.templates.find(subject);
  if (t == d.templates.end()) {
    std::string have;
    for (const auto& [name, tm] : d.templates) have += (have.empty() ? "" : ", ") + name;
    throw InputError("--subject", "no template for subject '" + subject + "' in " + d.path +
                                      (have.empty() ? " (the data has no templates)" : " (templates: " + have + ")"));
  }
  std::vector<std::array<int32_t, 3>> faces = d.faces;
  if (!a.mesh.empty()) faces = io::read_mesh(a.mesh).faces;
  if (faces.empty()) throw InputError(d.path, "the heat map needs mesh faces and the data has none: pass --mesh");

  io::PredictionSet ps = io::scan_predictions(pred);
  std::vector<double> sum(static_cast<size_t>(V), 0.0);
  int64_t frames = 0;
  int used = 0;
  for (const auto& f : io::select_predictions(ps, a.condition)) {
    auto it = d.sequences.find(f.id);
    if (it == d.sequences.end() || it->second.subject != subject) continue;
    if (!sequence.empty() && f.id != sequence) continue;
    VertexArray p = io::load_prediction(ps, f, V);
    metrics::AlignedPair al = metrics::align_frames(p, a.pred_fps, it->second.vertices, d.fps);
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

namespace {

struct PlotArgs {
  EvalArgs e;
  std::vector<std::string> preds;
  std::string sequence, out, svg, pdf, names, subject, csv, size;
  double range_max = 0, fps = 0;
  bool dtw = false;
};

Dataset load_for_plot(const EvalArgs& a, bool audio = false) {
  io::LoadOptions lo;
  lo.load_audio = audio;
  lo.data_fps = a.data_fps;
  lo.subject = a.subject;
  lo.verify_finite = false;  // the frames used are checked as the curves are computed
  return io::load_dataset(a.data, lo);
}

void add_eval_like_options(CLI::App* c, PlotArgs& p) {
  c->add_option("--data", p.e.data, "Ground truth (any layout eval accepts)")->required();
  c->add_option("--regions", p.e.regions, "Region file (for its lip_pair), as in eval");
  c->add_option("--lip-pair", p.e.lip_pair, "Upper,lower lip vertex (default as in eval)");
  c->add_option("--landmarks", p.e.landmarks, "FLAME static landmark embedding pickle (barycentric lip landmarks)");
  c->add_option("--mesh", p.e.mesh, "Mesh with the faces (landmarks; heat map)");
  c->add_option("--landmark-ids", p.e.landmark_ids, "Upper,lower landmark indices")->capture_default_str();
  c->add_option("--condition", p.e.condition, "Which _condition_<name> file to use");
  c->add_option("--data-fps", p.e.data_fps, "Ground-truth frame rate (default: the layout's)");
  c->add_option("--pred-fps", p.e.pred_fps, "Prediction frame rate")->capture_default_str();
}

/// time_s,ground_truth,<method>... with full double precision; a curve shorter than the longest
/// leaves its cells empty.
std::string curves_csv(const reports::LipDistanceCurves& c) {
  std::string s = "time_s,ground_truth";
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
    s += num(static_cast<double>(t) / c.fps) + "," + (t < c.gt.size() ? num(c.gt[t]) : "");
    for (const auto& [name, q] : c.methods) s += "," + (t < q.size() ? num(q[t]) : "");
    s += "\n";
  }
  return s;
}

void run_lip_distance(const PlotArgs& p) {
  Dataset d = load_for_plot(p.e);
  reports::LipDistanceCurves c = lip_distance_curves(p.e, d, p.preds, split_commas(p.names), p.sequence, p.dtw);
  reports::LineChart chart = reports::lip_distance_chart(c);
  if (!p.svg.empty() && !p.pdf.empty()) throw InputError("--svg", "give --svg or --pdf, not both");
  if (!p.csv.empty()) write_file_atomic(p.csv, curves_csv(c));
  reports::HeadlessDisplay x;
  reports::render_line_chart(chart, p.out, p.svg.empty() ? p.pdf : p.svg);
  std::printf("wrote %s%s (%zu frames at %g fps, %zu methods)\n", p.out.c_str(),
              p.svg.empty() && p.pdf.empty() ? "" : (" and " + (p.svg.empty() ? p.pdf : p.svg)).c_str(), c.gt.size(), c.fps,
              c.methods.size());
}

void run_heatmap(const PlotArgs& p) {
  Dataset d = load_for_plot(p.e);
  reports::Heatmap h = error_heatmap(p.e, d, p.preds.at(0), p.subject, p.sequence);
  h.range_max = p.range_max;
  reports::HeadlessDisplay x;
  reports::render_heatmap(h, p.out);
  double mx = 0, mean = 0;
  for (double v : h.values) {
    mx = std::max(mx, v);
    mean += v;
  }
  std::printf("wrote %s (mean %.4g mm, max %.4g mm over %zu vertices)\n", p.out.c_str(),
              mean / static_cast<double>(h.values.size()), mx, h.values.size());
}

/// "WxH" → (W, H). \throw InputError("--size", ...)
std::pair<int, int> parse_size(const std::string& s) {
  const size_t x = s.find_first_of("xX");
  auto num = [&](const std::string& t) {
    if (t.empty() || t.size() > 5 || t.find_first_not_of("0123456789") != std::string::npos)
      throw InputError("--size", "'" + s + "' is not WIDTHxHEIGHT in pixels, e.g. 1280x640");
    return std::stoi(t);
  };
  if (x == std::string::npos) throw InputError("--size", "'" + s + "' is not WIDTHxHEIGHT in pixels, e.g. 1280x640");
  return {num(s.substr(0, x)), num(s.substr(x + 1))};
}

void run_video(const PlotArgs& p) {
  if (p.fps < 0 || !std::isfinite(p.fps)) throw InputError("--fps", "frame rate must be positive");
  const auto [w, h] = parse_size(p.size);
  Dataset d = load_for_plot(p.e, /*audio=*/true);
  const int64_t V = vertex_count(d);
  const Sequence& s = find_sequence(d, p.sequence);
  std::vector<std::array<int32_t, 3>> faces = d.faces;
  if (!p.e.mesh.empty()) faces = io::read_mesh(p.e.mesh).faces;
  if (faces.empty()) throw InputError(d.path, "the video needs mesh faces and the data has none: pass --mesh");
  io::PredictionSet ps = io::scan_predictions(p.preds.at(0));
  io::PredictionFile f = prediction_for(ps, p.e.condition, p.sequence);
  VertexArray pred = io::load_prediction(ps, f, V);
  metrics::AlignedPair al = metrics::align_frames(pred, p.e.pred_fps, s.vertices, d.fps);
  if (al.gt.frames == 0) throw FormatError(f.path, "no frames to compare after alignment");

  reports::SideBySideVideo v;
  v.frames = al.gt.frames;
  v.vertices = V;
  v.left = al.gt.to_vector();
  v.right = al.pred.to_vector();
  v.faces = std::move(faces);
  v.right_label = p.names.empty() ? prediction_name(p.preds.at(0)) : p.names;
  v.title = p.sequence;
  v.frames_fps = al.fps;
  v.video_fps = p.fps > 0 ? p.fps : al.fps;
  v.width = w;
  v.height = h;
  // The sentence's audio, as a temporary wav for ffmpeg (removed afterwards, also on errors).
  std::optional<AtomicFile> wav;
  if (!s.audio.empty() && s.sample_rate > 0) {
    wav.emplace(p.out + ".audio.wav");
    io::Audio a;
    a.samples = s.audio;
    a.sample_rate = s.sample_rate;
    io::write_wav_pcm16(wav->temp_path(), a);
    v.audio_wav = wav->temp_path();
  }
  reports::HeadlessDisplay x;
  reports::VideoResult r = reports::render_side_by_side_video(v, p.out);
  for (const auto& n : r.notes) std::fprintf(stderr, "note: %s\n", n.c_str());
  if (v.audio_wav.empty())
    std::fprintf(stderr, "note: the data has no audio for '%s': %s has no sound\n", p.sequence.c_str(), r.path.c_str());
  std::printf("wrote %s (%lld frames, %dx%d, %g fps, %s%s)\n", r.path.c_str(), static_cast<long long>(r.frames), w, h,
              v.video_fps, r.codec.c_str(), r.audio ? ", with audio" : ", no audio");
}

}  // namespace

void add_plot(CLI::App& app) {
  auto* plot = app.add_subcommand(
      "plot", "Lip-distance plots, error heat maps and side-by-side videos (VTK, offscreen; starts Xvfb when there is no DISPLAY)");
  plot->require_subcommand(1);

  auto lp = std::make_shared<PlotArgs>();
  auto* l = plot->add_subcommand("lip-distance", "Lip distance (mm) over time (s) of one sequence: ground truth and each method");
  add_eval_like_options(l, *lp);
  l->add_option("--pred", lp->preds, "One or more prediction folders or .h5 stores")->required()->expected(1, -1);
  l->add_option("--sequence", lp->sequence, "Sequence id, <subject>_<sentence>")->required();
  l->add_option("--out", lp->out, "PNG file to write")->required();
  l->add_option("--svg", lp->svg, "Also write the chart as SVG");
  l->add_option("--pdf", lp->pdf, "Also write the chart as PDF");
  l->add_option("--csv", lp->csv, "Also write the curves as CSV (time_s, ground_truth, one column per method; mm)");
  l->add_option("--names", lp->names, "Legend names, comma-separated, one per --pred (default: folder names)");
  l->add_flag("--dtw", lp->dtw, "Draw the DTW alignment between the ground truth and the first method (Lip-Sync's matching)");
  l->callback([lp] { run_lip_distance(*lp); });

  auto hp = std::make_shared<PlotArgs>();
  auto* h = plot->add_subcommand("heatmap", "Per-vertex mean L2 error (mm) of one method on a subject's template mesh");
  add_eval_like_options(h, *hp);
  h->add_option("--pred", hp->preds, "Prediction folder or .h5 store")->required()->expected(1);
  h->add_option("--subject", hp->subject, "Subject whose sequences are averaged (and whose template is drawn)")->required();
  h->add_option("--sequence", hp->sequence, "Only this sequence (default: all of the subject's predicted sequences)");
  h->add_option("--range-max", hp->range_max, "Top of the colour scale in mm (default: the maximum error)");
  h->add_option("--out", hp->out, "PNG file to write")->required();
  h->callback([hp] {
    hp->e.subject = hp->subject;  // names the subject of an external-sequence folder as well
    run_heatmap(*hp);
  });

  auto vp = std::make_shared<PlotArgs>();
  vp->size = "1280x640";
  auto* v = plot->add_subcommand("video", "Side-by-side video of ground truth and prediction for one sequence (mp4; audio muxed with ffmpeg when on PATH)");
  add_eval_like_options(v, *vp);
  v->add_option("--pred", vp->preds, "Prediction folder or .h5 store")->required()->expected(1);
  v->add_option("--sequence", vp->sequence, "Sequence id, <subject>_<sentence>")->required();
  v->add_option("--out", vp->out, "Video to write: .mp4 (MPEG-4; falls back to Motion JPEG .avi) or .avi")->required();
  v->add_option("--fps", vp->fps, "Video frame rate (default: the aligned rate, the prediction's)");
  v->add_option("--size", vp->size, "WIDTHxHEIGHT in pixels, both halves together (even numbers)")->capture_default_str();
  v->add_option("--names", vp->names, "Label of the prediction (default: the folder's name)");
  v->callback([vp] { run_video(*vp); });
}

}  // namespace lipbench::cli
