// `lipbench plot lip-distance | heatmap | video`: lip distance over time for one sequence (ground
// truth and one or more methods), the per-vertex error on the template mesh, and a side-by-side
// video of ground truth and prediction, rendered with VTK. The data comes from pipeline/plot_data.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include "cli/commands.hpp"
#include "cli/option_names.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/audio.hpp"
#include "pipeline/plot_data.hpp"
#include "reports/headless.hpp"
#include "reports/video.hpp"

namespace lipbench::cli {
namespace {

struct PlotArgs {
  pipeline::EvalRequest e;
  std::vector<std::string> preds, outs;
  std::string sequence, out, svg, pdf, names, subject, csv, size, gt, panels;
  double range_max = 0, fps = 0;
  bool dtw = false, quiet = false;
};

void add_eval_like_options(CLI::App* c, PlotArgs& p, bool data_required = true) {
  auto* d = c->add_option("--data", p.e.data, "Ground truth (any layout eval accepts)");
  if (data_required) d->required();
  add_region_options(c, p.e);
  add_prediction_options(c, p.e);
  c->add_flag("--quiet", p.quiet, "No summary line on stdout, no notes on stderr");
}

/// "a", "a and b", "a, b and c".
std::string and_list(const std::vector<std::string>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i == 0 ? "" : i + 1 == v.size() ? " and " : ", ") + v[i];
  return s;
}

void run_lip_distance(const PlotArgs& args) {
  PlotArgs p = args;
  // Every file to write, each in the format of its extension: the --out files, then --svg / --pdf.
  std::vector<std::string> outs = p.outs;
  for (const auto& o : outs) (void)reports::chart_format(o);  // an unknown extension: before any work
  if (!p.svg.empty()) {
    if (reports::chart_format(p.svg) != "svg") throw InputError("--svg", "'" + p.svg + "' does not end in .svg");
    outs.push_back(p.svg);
  }
  if (!p.pdf.empty()) {
    if (reports::chart_format(p.pdf) != "pdf") throw InputError("--pdf", "'" + p.pdf + "' does not end in .pdf");
    outs.push_back(p.pdf);
  }
  if (!p.gt.empty() && !p.e.data.empty()) throw InputError("--gt", "give --gt FILE.npy or --data, not both");
  for (const auto& pred : p.preds) {
    std::error_code ec;
    if (!std::filesystem::exists(pred, ec)) throw InputError(pred, "prediction not found (--pred)");
  }
  const bool files_only = std::all_of(p.preds.begin(), p.preds.end(), pipeline::is_prediction_file);
  if (!files_only && p.e.data.empty())
    throw InputError("--data", "a prediction folder or store needs the ground truth: give --data and --sequence");
  if (!p.e.data.empty() && p.sequence.empty())
    throw InputError("--sequence", "give the sequence to draw (<subject>_<sentence>) with --data");
  reports::LipDistanceCurves c;
  if (!p.e.data.empty()) {
    Dataset d = pipeline::load_for_plot(p.e);
    c = pipeline::lip_distance_curves(p.e, d, p.preds, split_commas(p.names), p.sequence, p.dtw);
  } else {
    // One .npy prediction (or several), e.g. `lipbench run --out p.npy`: against one .npy of ground
    // truth, at --data-fps (default: the predictions' rate), or alone.
    const std::string title = !p.sequence.empty() ? p.sequence
                              : !p.gt.empty()      ? std::filesystem::path(p.gt).stem().string()
                                                   : std::filesystem::path(p.preds.front()).stem().string();
    if (!p.gt.empty()) {
      Dataset d = pipeline::ground_truth_file(p.gt, title, p.e.data_fps > 0 ? p.e.data_fps : p.e.pred_fps);
      c = pipeline::lip_distance_curves(p.e, d, p.preds, split_commas(p.names), title, p.dtw);
    } else {
      if (p.dtw) throw InputError("--dtw", "needs the ground truth: give --gt FILE.npy, or --data and --sequence");
      c = pipeline::prediction_lip_curves(p.e, p.preds, split_commas(p.names), title);
    }
  }
  reports::LineChart chart = reports::lip_distance_chart(c);
  // The CSV is written first and committed after the chart: a chart that cannot be written leaves no CSV.
  std::optional<AtomicFile> csv;
  if (!p.csv.empty()) {
    csv.emplace(p.csv);
    csv->write(pipeline::curves_csv(c));
  }
  {
    reports::HeadlessDisplay x;
    reports::render_line_chart(chart, outs);
  }
  if (csv) csv->commit();
  if (p.quiet) return;
  size_t frames = c.gt.size();
  for (const auto& [name, q] : c.methods) frames = std::max(frames, q.size());
  std::printf("wrote %s (%zu frames at %g fps, %zu methods%s)\n", and_list(outs).c_str(), frames, c.fps,
              c.methods.size(), c.gt.empty() ? ", no ground truth" : "");
}

void run_heatmap(const PlotArgs& args) {
  PlotArgs p = args;
  Dataset d = pipeline::load_for_plot(p.e);
  reports::Heatmap h = pipeline::error_heatmap(p.e, d, p.preds.at(0), p.subject, p.sequence);
  h.range_max = p.range_max;
  reports::HeadlessDisplay x;
  reports::render_heatmap(h, p.out);
  if (p.quiet) return;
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

/// --panels "gt,pred,error,curves" (any of them, in any order).
reports::VideoPanels parse_panels(const std::string& s) {
  reports::VideoPanels p{false, false, false, false};
  for (const std::string& x : split_commas(s)) {
    if (x == "gt") p.gt = true;
    else if (x == "pred") p.pred = true;
    else if (x == "error") p.error = true;
    else if (x == "curves") p.curves = true;
    else throw InputError("--panels", "'" + x + "' is not one of gt, pred, error, curves");
  }
  if (!p.gt && !p.pred && !p.error) throw InputError("--panels", "'" + s + "' has no mesh panel (gt, pred or error)");
  return p;
}

void run_video(const PlotArgs& args) {
  PlotArgs p = args;
  if (p.fps < 0 || !std::isfinite(p.fps)) throw InputError("--fps", "frame rate must be positive");
  if (p.range_max < 0 || !std::isfinite(p.range_max)) throw InputError("--range-max", "must be a positive number of mm");
  const auto [w, h] = parse_size(p.size);
  const reports::VideoPanels panels = parse_panels(p.panels);
  {
    // A folder that cannot be written fails now, naming --out with the system's reason (not a
    // temporary file beside it, after the frames were computed).
    AtomicFile probe(p.out);
    probe.write("");
  }
  Dataset d = pipeline::load_for_plot(p.e, /*audio=*/true);
  pipeline::VideoExtras extras;
  reports::SideBySideVideo v = pipeline::video_frames(p.e, d, p.preds.at(0), p.sequence, p.names, &extras);
  const Sequence& s = pipeline::find_sequence(d, p.sequence);
  v.video_fps = p.fps > 0 ? p.fps : v.frames_fps;
  v.width = w;
  v.height = h;
  const bool had_curves = v.panels.curves;
  v.panels.gt = panels.gt;
  v.panels.pred = panels.pred;
  v.panels.error = panels.error;
  v.panels.curves = panels.curves && had_curves;
  if (p.range_max > 0) v.error_max = p.range_max;
  if (!v.panels.error) v.errors.clear();
  if (!s.audio.empty() && s.sample_rate > 0) {
    v.sample_rate = reports::video_audio_rate(s.sample_rate);
    v.audio = io::resample_samples(s.audio, s.sample_rate, v.sample_rate);
  }
  reports::HeadlessDisplay x;
  reports::VideoResult r = reports::render_side_by_side_video(v, p.out);
  if (p.quiet) return;
  auto spell = [](std::string_view o) { return flag_of(o); };
  for (const auto& n : r.notes) std::fprintf(stderr, "note: %s\n", spell_options(n, spell).c_str());
  for (const auto& n : extras.missing)
    if (panels.curves || n.find("lip distance strip") == std::string::npos)
      std::fprintf(stderr, "note: %s\n", spell_options(n, spell).c_str());
  if (v.audio.empty())
    std::fprintf(stderr, "note: the data has no audio for '%s': %s has no sound\n", p.sequence.c_str(), r.path.c_str());
  char audio[64] = ", no audio";
  if (r.audio) std::snprintf(audio, sizeof audio, ", with audio (%.2f s)", r.audio_seconds);
  std::string metrics;  // the title's values, in full
  char buf[64];
  if (extras.lip_max_mm) {
    std::snprintf(buf, sizeof buf, "; lip_max %.6g mm", *extras.lip_max_mm);
    metrics += buf;
  }
  if (extras.lip_sync_mm) {
    std::snprintf(buf, sizeof buf, "%s lip_sync %.6g mm", metrics.empty() ? ";" : ",", *extras.lip_sync_mm);
    metrics += buf;
  }
  std::printf("wrote %s (%lld frames, %dx%d, %g fps, %s%s%s)\n", r.path.c_str(), static_cast<long long>(r.frames), w, h,
              v.video_fps, r.codec.c_str(), audio, metrics.c_str());
}

}  // namespace

void add_plot(CLI::App& app) {
  auto* plot = app.add_subcommand(
      "plot", "Lip-distance plots, error heat maps and side-by-side videos (VTK, offscreen; starts Xvfb when there is no DISPLAY)");
  plot->require_subcommand(1);

  auto lp = std::make_shared<PlotArgs>();
  auto* l = plot->add_subcommand("lip-distance", "Lip distance (mm) over time (s) of one sequence: ground truth and each method");
  add_eval_like_options(l, *lp, /*data_required=*/false);
  l->add_option("--pred", lp->preds,
                "One or more prediction folders, .h5 stores or single .npy files (e.g. `lipbench run --out p.npy`)")
      ->required()
      ->expected(1, -1);
  l->add_option("--gt", lp->gt,
                "Ground truth of single .npy predictions as one .npy file (T, V*3) at --data-fps (default: the "
                "prediction's rate); instead of --data. Without --gt and --data a .npy prediction is drawn alone");
  l->add_option("--sequence", lp->sequence, "Sequence id, <subject>_<sentence> (required with --data)");
  l->add_option("--out", lp->outs,
                "File(s) to write, each in the format of its extension: .png, .svg or .pdf (repeat --out, or list "
                "several, to write more than one)")
      ->required()
      ->expected(1, -1);
  l->add_option("--svg", lp->svg, "Also write the chart as SVG (a file ending in .svg)");
  l->add_option("--pdf", lp->pdf, "Also write the chart as PDF (a file ending in .pdf); --svg and --pdf combine");
  l->add_option("--csv", lp->csv, "Also write the curves as CSV (time_s, ground_truth, one column per method; mm)");
  l->add_option("--names", lp->names, "Legend names, comma-separated, one per --pred (default: folder names)");
  l->add_flag("--dtw", lp->dtw, "Draw the DTW alignment between the ground truth and the first method (Lip-Sync's matching)");
  l->callback([lp] {
    reports::require_renderer("plot lip-distance");  // a build without the renderer: before any work
    run_lip_distance(*lp);
  });

  auto hp = std::make_shared<PlotArgs>();
  auto* h = plot->add_subcommand("heatmap", "Per-vertex mean L2 error (mm) of one method on a subject's template mesh");
  add_eval_like_options(h, *hp);
  h->add_option("--pred", hp->preds, "Prediction folder or .h5 store")->required()->expected(1);
  h->add_option("--subject", hp->subject, "Subject whose sequences are averaged (and whose template is drawn)")->required();
  h->add_option("--sequence", hp->sequence, "Only this sequence (default: all of the subject's predicted sequences)");
  h->add_option("--range-max", hp->range_max, "Top of the colour scale in mm (default: the maximum error)");
  h->add_option("--out", hp->out, "PNG file to write (must end in .png)")->required();
  h->callback([hp] {
    reports::require_renderer("plot heatmap");
    hp->e.subject = hp->subject;  // names the subject of an external-sequence folder as well
    run_heatmap(*hp);
  });

  auto vp = std::make_shared<PlotArgs>();
  vp->size = "1280x640";
  vp->panels = "gt,pred,error,curves";
  auto* v = plot->add_subcommand(
      "video",
      "Video of one sequence: ground truth | prediction | per-vertex error, the lip-distance curves with a cursor under "
      "them, a title with the metrics, and the sentence's audio (mp4: H.264 + AAC)");
  add_eval_like_options(v, *vp);
  v->add_option("--pred", vp->preds, "Prediction folder or .h5 store")->required()->expected(1);
  v->add_option("--sequence", vp->sequence, "Sequence id, <subject>_<sentence>")->required();
  v->add_option("--out", vp->out, "Video to write: .mp4 (H.264 or MPEG-4 with AAC; falls back to Motion JPEG .avi) or .avi")
      ->required();
  v->add_option("--fps", vp->fps, "Video frame rate (default: the aligned rate, the prediction's)");
  v->add_option("--size", vp->size, "WIDTHxHEIGHT in pixels, the whole frame (even numbers)")->capture_default_str();
  v->add_option("--names", vp->names, "Label of the prediction (default: the folder's name)");
  v->add_option("--panels", vp->panels,
                "What to draw, comma-separated: gt, pred, error (mesh panels, left to right) and curves (the "
                "lip-distance strip)")
      ->capture_default_str();
  v->add_option("--range-max", vp->range_max, "Top of the error panel's colour scale in mm (default: the largest error)");
  v->callback([vp] {
    reports::require_renderer("plot video");
    run_video(*vp);
  });
}

}  // namespace lipbench::cli
