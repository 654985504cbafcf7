// `lipbench report`: report.md, a self-contained report.html, metrics.json (and report.tex) from
// eval result JSONs; with --data, lip-distance plots (and heat maps) of the methods are drawn too.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <set>

#include "cli/commands.hpp"
#include "core/strings.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/plot_data.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/dataset.hpp"
#include "io/predictions.hpp"
#include "reports/compare.hpp"
#include "reports/headless.hpp"
#include "reports/report.hpp"

namespace lipbench::cli {
namespace {
namespace fs = std::filesystem;

struct ReportArgs {
  pipeline::EvalRequest e;
  std::vector<std::string> results, preds, published;
  std::string out, images, title = "lipbench report", sequences, layout;
  int plots = 2;
  int bootstrap = 1000;
  uint64_t seed = 12345;
  bool latex = false, heatmaps = false, dtw = true;
  bool pred_fps_given = false;
};

nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw FormatError(path, std::string("not valid JSON: ") + e.what());
  }
}

/// `--published NAME|FILE`: a file path, else reports/published/NAME.json of the source tree.
reports::PublishedTable load_published(const std::string& spec) {
  std::string path = spec;
  if (!fs::exists(path)) {
    std::string dir = reports::published_dir();
    path = dir + "/" + spec + ".json";
    if (dir.empty() || !fs::exists(path))
      throw InputError("--published", "no published table '" + spec + "' (not a file, and not in " +
                                          (dir.empty() ? std::string("the source tree") : dir) + ")");
  }
  return reports::read_published_table(read_json_file(path), path);
}

std::string safe_file_name(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.') ? c : '_';
  return o;
}

void run_report(ReportArgs a) {
  std::vector<reports::ReportInput> inputs;
  for (const auto& r : a.results) inputs.push_back({r, read_json_file(r), ""});
  reports::ReportOptions opt;
  opt.title = a.title;
  opt.latex = a.latex;
  opt.layout = a.layout;
  if (!a.layout.empty()) (void)reports::ablation_table(inputs, a.layout);  // fail before drawing anything
  opt.bootstrap = a.bootstrap;
  opt.seed = a.seed;
  for (const auto& p : a.published) opt.published.push_back(load_published(p));

  std::vector<std::string> image_paths;
  for (const auto& im : split_commas(a.images)) {
    if (!fs::exists(im)) throw InputError(im, "image not found (--images)");
    std::ifstream in(im, std::ios::binary);
    char sig[8] = {};
    if (!in.read(sig, 8) || std::string(sig, 8) != std::string("\x89PNG\r\n\x1a\n", 8))
      throw InputError(im, "not a PNG image");
    image_paths.push_back(im);
  }

  fs::create_directories(a.out);

  // ---- plots from the data and the predictions ----
  if (!a.e.data.empty()) {
    std::vector<std::string> preds = a.preds;
    if (preds.empty())
      for (const auto& in : inputs)
        if (in.result.contains("pred") && in.result["pred"].contains("path") && in.result["pred"]["path"].is_string())
          preds.push_back(in.result["pred"]["path"].get<std::string>());
    if (preds.empty()) throw InputError("--pred", "no prediction folders for the plots (give --pred)");
    if (!a.pred_fps_given && inputs[0].result.contains("pred") && inputs[0].result["pred"].contains("fps") &&
        inputs[0].result["pred"]["fps"].is_number())
      a.e.pred_fps = inputs[0].result["pred"]["fps"].get<double>();
    io::LoadOptions lo;
    lo.data_fps = a.e.data_fps;
    lo.subject = a.e.subject;
    lo.verify_finite = false;
    Dataset d = io::load_dataset(a.e.data, lo);
    // sequences to plot: --sequences, else the first ones every method has predicted
    std::vector<std::string> seqs = split_commas(a.sequences);
    if (seqs.empty()) {
      std::set<std::string> common;
      for (size_t k = 0; k < preds.size(); ++k) {
        std::set<std::string> ids;
        for (const auto& f : io::select_predictions(io::scan_predictions(preds[k]), a.e.condition))
          if (d.sequences.count(f.id)) ids.insert(f.id);
        if (k == 0) common = ids;
        else {
          std::set<std::string> both;
          std::set_intersection(common.begin(), common.end(), ids.begin(), ids.end(), std::inserter(both, both.end()));
          common = both;
        }
      }
      for (const auto& id : common)
        if (static_cast<int>(seqs.size()) < a.plots) seqs.push_back(id);
    }
    std::vector<std::string> names;
    for (const auto& p : preds) names.push_back(pipeline::prediction_name(p));
    reports::HeadlessDisplay x;
    for (const auto& id : seqs) {
      auto c = pipeline::lip_distance_curves(a.e, d, preds, names, id, a.dtw);
      std::string png = (fs::path(a.out) / ("lip_distance_" + safe_file_name(id) + ".png")).string();
      reports::render_line_chart(reports::lip_distance_chart(c), png);
      std::fprintf(stderr, "wrote %s\n", png.c_str());
      image_paths.push_back(png);
    }
    if (a.heatmaps && !seqs.empty()) {
      const std::string subject = d.sequences.at(seqs.front()).subject;
      std::vector<reports::Heatmap> maps;
      double top = 0;
      for (const auto& p : preds) {
        maps.push_back(pipeline::error_heatmap(a.e, d, p, subject, ""));
        for (double v : maps.back().values) top = std::max(top, v);
      }
      for (size_t k = 0; k < preds.size(); ++k) {
        maps[k].range_max = top;  // one colour scale for all methods
        std::string png = (fs::path(a.out) / ("heatmap_" + safe_file_name(names[k]) + "_" + safe_file_name(subject) + ".png")).string();
        reports::render_heatmap(maps[k], png);
        std::fprintf(stderr, "wrote %s\n", png.c_str());
        image_paths.push_back(png);
      }
    }
  }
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
  // everything is built before anything is written
  write_file_atomic((fs::path(a.out) / "report.md").string(), f.markdown);
  write_file_atomic((fs::path(a.out) / "report.html").string(), f.html);
  write_file_atomic((fs::path(a.out) / "metrics.json").string(), f.metrics.dump(2) + "\n");
  if (a.latex) write_file_atomic((fs::path(a.out) / "report.tex").string(), f.latex);
  if (!a.layout.empty()) {
    write_file_atomic((fs::path(a.out) / "ablation.csv").string(), f.ablation_csv);
    write_file_atomic((fs::path(a.out) / "ablation.tex").string(), f.ablation_latex);
  }
  std::printf("wrote %s/report.md, report.html, metrics.json%s%s (%zu methods, %zu figures)\n", a.out.c_str(),
              a.latex ? ", report.tex" : "", a.layout.empty() ? "" : ", ablation.csv, ablation.tex", inputs.size(),
              opt.images.size());
}

}  // namespace

void add_report(CLI::App& app) {
  auto a = std::make_shared<ReportArgs>();
  auto* c = app.add_subcommand("report", "report.md, self-contained report.html, metrics.json (and report.tex) from eval results");
  c->add_option("--results", a->results, "Result JSONs of `lipbench eval --json`, one per method")->required()->expected(1, -1);
  c->add_option("--out", a->out, "Output folder")->required();
  c->add_option("--title", a->title, "Report title")->capture_default_str();
  c->add_option("--images", a->images, "Extra PNG files to include, comma-separated (PNGs already in --out are included too)");
  c->add_flag("--latex", a->latex, "Also write a booktabs table report.tex");
  c->add_option("--layout", a->layout,
                "Ablation table first, from the results' \"ablation\" field (lipbench ablate): ablation-refs (rows by "
                "number of reference sequences, seed Table 1) or stages (initial / stage 1 / stage 2, seed Table 2); "
                "also writes ablation.csv and ablation.tex")
      ->check(CLI::IsMember({"ablation-refs", "stages", "ablation-stages"}));
  c->add_option("--published", a->published, "Published reference rows: a table name (seed-table1, seed-table2) or a JSON file")->expected(1, -1);
  c->add_option("--bootstrap", a->bootstrap, "Bootstrap resamples for 95% CIs over sequences (0 = none)")->capture_default_str();
  c->add_option("--seed", a->seed, "Seed of the bootstrap")->capture_default_str();
  // plots
  c->add_option("--data", a->e.data, "Ground truth: draw lip-distance plots of the methods (predictions from the results' pred paths or --pred)");
  c->add_option("--pred", a->preds, "Prediction folders/stores for the plots (default: the results' pred paths)")->expected(1, -1);
  c->add_option("--sequences", a->sequences, "Sequences to plot, comma-separated (default: the first --plots sequences all methods have)");
  c->add_option("--plots", a->plots, "Number of lip-distance plots when --sequences is not given")->capture_default_str();
  c->add_flag("--heatmaps", a->heatmaps, "Also draw per-vertex error heat maps (first plotted subject)");
  c->add_flag("!--no-dtw", a->dtw, "No DTW alignment lines in the plots");
  c->add_option("--regions", a->e.regions, "Region file (lip_pair), as in eval");
  c->add_option("--lip-pair", a->e.lip_pair, "Upper,lower lip vertex, as in eval");
  c->add_option("--landmarks", a->e.landmarks, "FLAME static landmark embedding pickle, as in eval");
  c->add_option("--mesh", a->e.mesh, "Mesh with the faces, as in eval");
  c->add_option("--landmark-ids", a->e.landmark_ids, "Upper,lower landmark indices")->capture_default_str();
  c->add_option("--condition", a->e.condition, "Which _condition_<name> file to use");
  c->add_option("--data-fps", a->e.data_fps, "Ground-truth frame rate (default: the layout's)");
  auto* pf = c->add_option("--pred-fps", a->e.pred_fps, "Prediction frame rate (default: the first result's pred.fps)");
  c->callback([a, pf] {
    a->pred_fps_given = pf->count() > 0;
    run_report(*a);
  });
}

}  // namespace lipbench::cli
