#include "pipeline/report.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <set>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/strings.hpp"
#include "io/dataset_loader.hpp"
#include "io/json_file.hpp"
#include "io/predictions.hpp"
#include "io/regions.hpp"
#include "pipeline/param_predictions.hpp"
#include "pipeline/plot_data.hpp"
#include "pipeline/printed_scale.hpp"
#include "pipeline/result_paths.hpp"
#include "reports/compare.hpp"
#include "reports/headless.hpp"
#include "reports/report.hpp"

namespace lipbench::pipeline {
namespace {
namespace fs = std::filesystem;

/// `--published NAME|FILE`: a file path, else reports/published/NAME.json of the source tree.
reports::PublishedTable load_published(const std::string& spec) {
  std::string path = spec;
  if (!fs::exists(path)) {
    std::string dir = reports::published_dir();
    path = dir + "/" + spec + ".json";
    if (dir.empty() || !fs::exists(path))
      throw OptionError("published", "no published table '" + spec + "' (not a file, and not in " +
                                          (dir.empty() ? std::string("the source tree") : dir) + ")");
  }
  return reports::read_published_table(io::read_json_file(path), path);
}

/// The dataset a result was measured on, in the terms of a published table's "dataset": the layout
/// of the result's data (eval JSON data.layout); "" when it says nothing about the dataset (h5, external).
std::string dataset_of_layout(const std::string& layout) {
  if (layout == "vocaset_raw" || layout == "faceformer") return "vocaset";
  if (layout == "biwi" || layout == "multiface" || layout == "scantalk") return layout;
  return "";
}

/// (dataset, split) of each result that records both.
std::set<std::pair<std::string, std::string>> result_datasets(const std::vector<reports::ReportInput>& inputs) {
  std::set<std::pair<std::string, std::string>> out;
  for (const auto& in : inputs) {
    const auto& d = in.result.contains("data") ? in.result["data"] : nlohmann::json();
    if (!d.is_object() || !d.contains("layout") || !d["layout"].is_string() || !d.contains("split") || !d["split"].is_string())
      continue;
    const std::string ds = dataset_of_layout(d["layout"].get<std::string>());
    if (!ds.empty()) out.emplace(ds, d["split"].get<std::string>());
  }
  return out;
}

/// `--published auto`: every bundled table whose dataset and split match one of the results.
std::vector<reports::PublishedTable> auto_published(const std::set<std::pair<std::string, std::string>>& have) {
  std::vector<reports::PublishedTable> out;
  const std::string dir = reports::published_dir();
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    reports::PublishedTable t = reports::read_published_table(io::read_json_file(f.string()), f.string());
    if (!t.dataset.empty() && have.count({t.dataset, t.split})) out.push_back(std::move(t));
  }
  if (out.empty()) {
    std::string on;
    for (const auto& [ds, sp] : have) on += (on.empty() ? "" : ", ") + ds + " " + sp;
    std::fprintf(stderr, "note: --published auto: no published table in %s for %s\n", dir.c_str(),
                 on.empty() ? "these results (they record no known dataset and split)" : on.c_str());
  }
  return out;
}

/// --out DIR, created with its parents. \throw IOError naming DIR (a file in the way, no permission)
void create_output_folder(const std::string& dir) {
  std::error_code ec;
  if (fs::is_directory(dir, ec)) return;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir))
    throw IOError(dir, "cannot create the output folder: " + (ec ? ec.message() : std::string("not a folder")));
}

/// The sequence ids every result scored (its "sequences"[].id); nullopt when no result lists them
/// (another producer's JSON): then nothing is restricted.
std::optional<std::set<std::string>> scored_in_all(const std::vector<reports::ReportInput>& inputs) {
  std::optional<std::set<std::string>> out;
  for (const auto& in : inputs) {
    if (!in.result.contains("sequences") || !in.result["sequences"].is_array()) continue;
    std::set<std::string> ids;
    for (const auto& q : in.result["sequences"])
      if (q.is_object() && q.contains("id") && q["id"].is_string()) ids.insert(q["id"].get<std::string>());
    if (!out) {
      out = std::move(ids);
    } else {
      std::set<std::string> both;
      std::set_intersection(out->begin(), out->end(), ids.begin(), ids.end(), std::inserter(both, both.end()));
      out = std::move(both);
    }
  }
  return out;
}

/// Why no lip distance can be drawn on `d` ("" when it can): no --lip-pair, no --landmarks, no
/// lip_pair in the regions file, and the mesh is not FLAME's — eval's case for skipping lip_sync.
std::string missing_lip_pair(const EvalRequest& e, const Dataset& d) {
  if (!e.lip_pair.empty() || !e.landmarks.empty()) return "";
  const int64_t V = vertex_count(d);
  if (V == 5023) return "";  // FLAME's default pair
  if (!e.regions.empty()) {
    if (io::read_regions(e.regions, V).lip_pair) return "";
  } else if (!d.regions.empty() && d.lip_pair) {
    return "";
  }
  return "no lip pair is known for the " + d.layout + " mesh (V = " + std::to_string(V) + ")";
}

std::string safe_file_name(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.') ? c : '_';
  return o;
}

}  // namespace

ReportFolder write_report_folder(ReportRequest a) {
  std::vector<reports::ReportInput> inputs;
  for (const auto& r : a.results) inputs.push_back({r, io::read_json_file(r), ""});
  // --as-printed: every result's printed numbers, checked before anything is drawn (printed_scale.hpp)
  std::vector<std::pair<std::string, std::vector<PrintedValue>>> printed;
  if (a.as_printed)
    for (const auto& in : inputs) printed.emplace_back(reports::method_name(in.result), as_printed_values(in.result, in.path));
  reports::ReportOptions opt;
  opt.title = a.title;
  opt.latex = a.latex;
  opt.layout = a.layout;
  if (!a.layout.empty()) (void)reports::ablation_table(inputs, a.layout);  // fail before drawing anything
  opt.bootstrap = a.bootstrap;
  opt.seed = a.seed;
  const auto have = result_datasets(inputs);
  for (const auto& p : a.published) {
    if (p == "auto") {
      for (auto& t : auto_published(have)) opt.published.push_back(std::move(t));
      continue;
    }
    reports::PublishedTable t = load_published(p);
    // A table measured on another dataset or split is not put beside these numbers.
    if (!t.dataset.empty() && !have.empty() && !have.count({t.dataset, t.split})) {
      std::string on;
      for (const auto& [ds, sp] : have) on += (on.empty() ? "" : ", ") + ds + " " + sp;
      throw OptionError("published", "table '" + (t.name.empty() ? p : t.name) + "' is for " + t.dataset + " " + t.split +
                                          "; the results are on " + on);
    }
    opt.published.push_back(std::move(t));
  }

  std::vector<std::string> image_paths;
  for (const auto& im : split_commas(a.images)) {
    if (!fs::exists(im)) throw InputError(im, "image not found (" + option_ref("images") + ")");
    std::ifstream in(im, std::ios::binary);
    char sig[8] = {};
    if (!in.read(sig, 8) || std::string(sig, 8) != std::string("\x89PNG\r\n\x1a\n", 8))
      throw InputError(im, "not a PNG image");
    image_paths.push_back(im);
  }

  if (a.e.data.empty() && a.viewer_given)
    throw OptionError("viewer", "the viewer needs the ground truth: give " + option_ref("data"));
  pipeline::ViewerBlock viewer;
  // ---- plots from the data and the predictions ----
  if (!a.e.data.empty()) {
    std::vector<std::string> preds = a.preds;
    if (preds.empty())  // the results' own predictions, wherever the report runs from
      for (const auto& in : inputs)
        if (auto p = resolve_result_path(in.path, in.result, "pred", "give the predictions with " + option_ref("pred"))) {
          preds.push_back(*p);
          // A method scored over every condition (a FaceFormer / CodeTalker run with the official
          // test rule) is drawn with its first one, unless --condition names one for all.
          const nlohmann::json& pr = in.result.contains("pred") ? in.result["pred"] : nlohmann::json();
          if (a.e.condition.empty() && pr.is_object() && pr.contains("condition") && pr["condition"] == "all" && pr.contains("conditions") &&
              pr["conditions"].is_array() && !pr["conditions"].empty() && pr["conditions"][0].is_string()) {
            a.e.plot_conditions[*p] = pr["conditions"][0].get<std::string>();
            if (a.on_note)
              a.on_note("note: " + pipeline::prediction_name(*p) + " was scored over " + std::to_string(pr["conditions"].size()) +
                        " conditions; its plots and viewer show condition " + a.e.plot_conditions[*p]);
          }
        }
    if (preds.empty()) throw OptionError("pred", "no prediction folders for the plots (give " + option_ref("pred") + ")");
    Dataset d = load_for_plot(a.e, /*audio=*/a.viewer.on);  // the viewer plays the sentences' audio
    // the results' own prediction rate, unless --pred-fps says otherwise
    if (!a.e.pred_fps_given && inputs[0].result.contains("pred") && inputs[0].result["pred"].contains("fps") &&
        inputs[0].result["pred"]["fps"].is_number())
      a.e.pred_fps = inputs[0].result["pred"]["fps"].get<double>();
    // ... and its FLAME parameter layout and model, unless --pred-params says otherwise
    result_params(inputs[0].result, a.e.pred_params, a.e.flame_model, a.e.pred_basis, a.e.pred_basis_channels);
    // sequences to plot: --sequences, else the first ones every method has predicted and every
    // result has scored (a folder may hold more than its result covers: another split, another subject)
    std::vector<std::string> seqs = split_commas(a.sequences);
    const std::optional<std::set<std::string>> scored = scored_in_all(inputs);
    if (seqs.empty()) {
      std::set<std::string> common;
      for (size_t k = 0; k < preds.size(); ++k) {
        std::set<std::string> ids;
        for (const auto& f : io::select_predictions(io::scan_predictions(preds[k], scan_options(a.e)), pipeline::plot_condition(a.e, preds[k]), a.e.sample))
          if (d.sequences.count(f.id) && (!scored || scored->count(f.id))) ids.insert(f.id);
        if (k == 0) common = ids;
        else {
          std::set<std::string> both;
          std::set_intersection(common.begin(), common.end(), ids.begin(), ids.end(), std::inserter(both, both.end()));
          common = both;
        }
      }
      for (const auto& id : common)
        if (static_cast<int>(seqs.size()) < a.plots) seqs.push_back(id);
      if (seqs.empty() && a.plots > 0 && a.on_note)
        a.on_note("note: no sequence is scored in every result and predicted by every method: no lip-distance plots");
    }
    std::vector<std::string> names;
    for (const auto& p : preds) names.push_back(pipeline::prediction_name(p));
    // As eval skips lip_sync when the mesh has no known lip pair, the report skips the lip-distance plots.
    const std::string no_pair = missing_lip_pair(a.e, d);
    if (!no_pair.empty() && !seqs.empty() && a.on_note)
      a.on_note("note: " + no_pair + "; lip-distance plots skipped (pass --lip-pair U,L or --landmarks)");
    viewer = build_viewer(a.e, d, preds, names, inputs[0].result, no_pair, a.viewer, scored ? &*scored : nullptr);
    if (a.on_note)
      for (const auto& n : viewer.notes) a.on_note("note: " + n);
    opt.viewer_html = viewer.html;
    create_output_folder(a.out);  // after every check above: a refused report leaves no folder
    std::optional<reports::HeadlessDisplay> x;
    if ((no_pair.empty() && !seqs.empty()) || (a.heatmaps && !seqs.empty())) x.emplace();
    for (const auto& id : no_pair.empty() ? seqs : std::vector<std::string>{}) {
      auto c = pipeline::lip_distance_curves(a.e, d, preds, names, id, a.dtw);
      std::string png = (fs::path(a.out) / ("lip_distance_" + safe_file_name(id) + ".png")).string();
      reports::render_line_chart(reports::lip_distance_chart(c), png);
      if (a.on_note) a.on_note("wrote " + png);
      image_paths.push_back(png);
    }
    if (a.heatmaps && !seqs.empty()) {
      const std::string subject = d.sequences.at(seqs.front()).subject;
      std::vector<reports::Heatmap> maps;
      double top = 0;
      for (const auto& p : preds) {
        maps.push_back(pipeline::error_heatmap(a.e, d, p, subject, "", scored ? &*scored : nullptr));
        for (double v : maps.back().values) top = std::max(top, v);
      }
      for (size_t k = 0; k < preds.size(); ++k) {
        maps[k].range_max = top;  // one colour scale for all methods
        std::string png = (fs::path(a.out) / ("heatmap_" + safe_file_name(names[k]) + "_" + safe_file_name(subject) + ".png")).string();
        reports::render_heatmap(maps[k], png);
        if (a.on_note) a.on_note("wrote " + png);
        image_paths.push_back(png);
      }
    }
  }
  create_output_folder(a.out);
  // PNGs already in DIR (e.g. from `lipbench plot`) are included too.
  std::vector<std::string> found;
  for (const auto& e : fs::directory_iterator(a.out))
    if (e.is_regular_file() && e.path().extension() == ".png") found.push_back(e.path().string());
  std::sort(found.begin(), found.end());
  std::set<std::string> seen;
  for (const auto& p : image_paths) seen.insert(fs::weakly_canonical(p).string());
  for (const auto& p : found)
    if (!seen.count(fs::weakly_canonical(p).string())) image_paths.push_back(p);

  for (const auto& p : image_paths) {
    // Markdown links images by file name: copy images from elsewhere into DIR.
    fs::path dst = fs::path(a.out) / fs::path(p).filename();
    if (fs::weakly_canonical(dst) != fs::weakly_canonical(p)) {
      std::ifstream in(p, std::ios::binary);
      std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      write_file_atomic(dst.string(), bytes);
    }
    std::string stem = fs::path(p).stem().string();
    std::string caption = stem.rfind("lip_distance_", 0) == 0 ? "Lip distance over time, " + stem.substr(13)
                          : stem.rfind("heatmap_", 0) == 0     ? "Per-vertex mean L2 error, " + stem.substr(8)
                                                               : stem;
    opt.images.push_back({p, caption});
  }

  reports::ReportFiles f = reports::build_report(inputs, opt);
  std::string printed_md;
  if (a.as_printed) {
    printed_md = as_printed_markdown(printed);
    f.markdown += printed_md;
    const auto end = f.html.rfind("</body>");
    f.html.insert(end == std::string::npos ? f.html.size() : end, as_printed_html(printed));
  }
  // everything is built before anything is written
  write_file_atomic((fs::path(a.out) / "report.md").string(), f.markdown);
  write_file_atomic((fs::path(a.out) / "report.html").string(), f.html);
  write_file_atomic((fs::path(a.out) / "metrics.json").string(), f.metrics.dump(2) + "\n");
  if (a.latex) write_file_atomic((fs::path(a.out) / "report.tex").string(), f.latex);
  if (!a.layout.empty()) {
    write_file_atomic((fs::path(a.out) / "ablation.csv").string(), f.ablation_csv);
    write_file_atomic((fs::path(a.out) / "ablation.tex").string(), f.ablation_latex);
  }
  ReportFolder r;
  r.methods = inputs.size();
  r.figures = opt.images.size();
  r.warnings = f.warnings;
  r.as_printed_markdown = printed_md;
  r.viewer = viewer.shown;
  r.viewer_bytes = viewer.bytes;
  return r;
}

}  // namespace lipbench::pipeline
