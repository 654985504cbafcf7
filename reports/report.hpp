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
/// build_report reads the inputs into a ReportModel (report_model.hpp) and renders it:
/// render_md.cpp, render_html.cpp, render_tex.cpp; the ablation section comes from
/// ablation_table.hpp, the confidence intervals from stats.hpp.
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

// Declared here before they had their own files, so that every user of report.hpp still sees
// them: the ablation tables (AblationTable, ablation_markdown, ...), bootstrap_ci95, base64.
#include "reports/ablation_table.hpp"
#include "reports/escape.hpp"
#include "reports/stats.hpp"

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
  /// Optional: what the numbers were measured on ("biwi", "vocaset", "multiface", "scantalk") and the
  /// split ("test-a", "test", ...). Empty: the table is shown whatever the results are on.
  std::string dataset;
  std::string split;
};

/// Folder of the bundled published tables (reports/published of the source tree), overridable by
/// the environment variable LIPBENCH_PUBLISHED_DIR.
std::string published_dir();

/// \throw FormatError naming `path` for a file that is not a published-table JSON
PublishedTable read_published_table(const nlohmann::json& j, const std::string& path);

/// The ablation table of `report --layout` (ablation_table.hpp) from the report's inputs, rows
/// sorted; the result paths are the rows' sources. \throw as build_ablation_table
AblationTable ablation_table(const std::vector<ReportInput>& results, const std::string& layout);

struct ReportOptions {
  std::string title = "lipbench report";
  std::string layout;  ///< "" or an ablation layout: the ablation table goes first in md / html
  std::vector<ReportImage> images;
  std::vector<PublishedTable> published;
  bool latex = false;
  int bootstrap = 0;        ///< resamples for 95 % CIs over sequences (0 = none)
  uint64_t seed = 12345;    ///< of the bootstrap (deterministic)
  /// report.html's viewer section (reports/viewer.hpp, viewer_html), placed after the figures; "" = none
  std::string viewer_html;
};

struct ReportFiles {
  std::string markdown;
  std::string html;
  std::string latex;       ///< empty unless ReportOptions::latex
  std::string ablation_csv, ablation_latex;  ///< empty unless ReportOptions::layout
  nlohmann::json metrics;  ///< method → metric → {"value", "unit", "dialect", "aggregation", "better"}
  /// What the reader of the report should look at, also for the command to print: the methods'
  /// models differ in first_token (ReportModel::first_token_note).
  std::vector<std::string> warnings;
};

/// Builds every report file in memory (reads the image files to embed them).
/// \throw FormatError naming the result file when a result lacks "metrics" or a numeric value;
///        InputError when an image cannot be read or is not a PNG; InputError for no results
ReportFiles build_report(const std::vector<ReportInput>& results, const ReportOptions& opt);

}  // namespace lipbench::reports
