#pragma once
/// \file report.hpp
/// The report of one or more result JSONs (`lipbench eval --json`): Markdown, a self-contained
/// HTML page (inline CSS, PNGs embedded as data URIs, no external resources), an optional
/// booktabs LaTeX table and the merged summary `metrics.json`.
///
///   std::vector<ReportInput> in = {{"out/ridge.json", ridge_json, ""}, ...};   // method "" = folder name
///   ReportFiles f = build_report(in, {.images = {{"out/lip.png", "lip distance"}}});
///   write_file_atomic("out/report.md", f.markdown);  write_file_atomic("out/report.html", f.html);
///
/// Contents: summary table (methods × metrics, units and better-direction arrows in the headers,
/// best value per column bold), published reference rows (marked "published, not re-measured"),
/// optional 95 % bootstrap confidence intervals over sequences, per-subject means, the
/// per-sequence table (collapsed), provenance of every number, and the images.
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace lipbench::reports {

struct ReportInput {
  std::string path;       ///< the result file (for provenance and error messages)
  nlohmann::json result;  ///< its parsed content
  std::string method;     ///< display name; empty = the pred path's folder name (method_name)
};

struct ReportImage {
  std::string path;     ///< a PNG file, embedded in the HTML, linked by file name in the Markdown
  std::string caption;
};

/// A published table (reports/published/*.json): values as printed in a paper.
struct PublishedTable {
  std::string name;    ///< e.g. "seed-table1"
  std::string title;   ///< e.g. "Imitator (Thambiraja et al.), Table 1"
  std::string source;  ///< where the numbers were printed
  std::map<std::string, std::string> columns;  ///< our metric name → printed column header
  /// method → metric → value, in the unit of our metric
  std::vector<std::pair<std::string, std::map<std::string, double>>> rows;
  std::string note;    ///< e.g. scaling of the printed values
};

/// Folder of the bundled published tables (reports/published of the source tree), overridable by
/// the environment variable LIPBENCH_PUBLISHED_DIR.
std::string published_dir();

/// \throw FormatError naming `path` for a file that is not a published-table JSON
PublishedTable read_published_table(const nlohmann::json& j, const std::string& path);

/// The seed's ablation layouts (`report --layout`): rows from result JSONs that carry
///   "ablation": {"kind": "refs", "refs": N}          (Table 1: rows by number of reference sequences)
///   "ablation": {"kind": "stages", "stage": S}       (Table 2: S = "initial" | "style" | "basis")
/// as `lipbench ablate` writes them; columns Lip-Sync, Lip-max, L2^lip (= l2_lip_imitator, as the
/// published tables map it) and L2^face, all mm, lower is better.
struct AblationRow {
  std::string label;   ///< "4 reference sequences", "after stage 1 (style code)"
  int refs = 0;        ///< kind "refs"
  std::string stage;   ///< kind "stages"
  std::string source;  ///< the result file
  std::map<std::string, double> values;  ///< metric → mm
};

struct AblationTable {
  std::string layout;  ///< "ablation-refs" | "stages"
  std::vector<AblationRow> rows;  ///< refs ascending / initial, style, basis
};

/// The four columns, in order: lip_sync, lip_max, l2_lip_imitator, l2_face.
const std::vector<std::string>& ablation_metrics();

/// \throw InputError("--layout", ...) for an unknown layout; FormatError naming the result file
///        when it has no "ablation" field, the other kind, an unknown stage, a refs count < 1, a
///        row that repeats another's (naming both files), or lacks one of the four metrics
AblationTable ablation_table(const std::vector<ReportInput>& results, const std::string& layout);
std::string ablation_markdown(const AblationTable& t);
std::string ablation_html(const AblationTable& t);
/// refs|stage,label,lip_sync_mm,lip_max_mm,l2_lip_imitator_mm,l2_face_mm,result (full precision)
std::string ablation_csv(const AblationTable& t);
/// booktabs table (needs \usepackage{booktabs})
std::string ablation_latex(const AblationTable& t);

struct ReportOptions {
  std::string title = "lipbench report";
  std::string layout;  ///< "" or an ablation layout: the ablation table goes first in md / html
  std::vector<ReportImage> images;
  std::vector<PublishedTable> published;
  bool latex = false;
  int bootstrap = 0;        ///< resamples for 95 % CIs over sequences (0 = none)
  uint64_t seed = 12345;    ///< of the bootstrap (deterministic)
};

struct ReportFiles {
  std::string markdown;
  std::string html;
  std::string latex;       ///< empty unless ReportOptions::latex
  std::string ablation_csv, ablation_latex;  ///< empty unless ReportOptions::layout
  nlohmann::json metrics;  ///< method → metric → {"value", "unit", "dialect", "aggregation", "better"}
};

/// Builds every report file in memory (reads the image files to embed them).
/// \throw FormatError naming the result file when a result lacks "metrics" or a numeric value;
///        InputError when an image cannot be read or is not a PNG; InputError for no results
ReportFiles build_report(const std::vector<ReportInput>& results, const ReportOptions& opt);

/// Percentile bootstrap 95 % CI of the mean of `values` (resampling sequences with replacement),
/// deterministic for a seed. Returns {low, high}; {v, v} for a single value.
std::pair<double, double> bootstrap_ci95(const std::vector<double>& values, int resamples, uint64_t seed);

/// RFC 4648 base64 (for data URIs).
std::string base64(const std::string& bytes);

}  // namespace lipbench::reports
