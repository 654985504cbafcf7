#pragma once
/// \file report.hpp
/// The report job (`lipbench report`): read eval result JSONs, optionally draw lip-distance plots
/// and heat maps from the data and the predictions (pipeline/plot_data.hpp, reports/plot.hpp),
/// collect the figures, build the tables (reports/report.hpp) and write report.md, report.html,
/// metrics.json (report.tex, ablation.csv/.tex) into one folder.
///
///   pipeline::ReportRequest r;
///   r.results = {"lb/ridge.json", "lb/static.json"};  r.out = "report/";
///   pipeline::ReportFolder f = pipeline::write_report_folder(r);
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "pipeline/evaluate.hpp"
#include "pipeline/report_viewer.hpp"

namespace lipbench::pipeline {

struct ReportRequest {
  EvalRequest e;                     ///< data, regions, lip source, condition, fps of the plots (e.data empty = no plots;
                                     ///< without e.pred_fps_given, the first result's pred.fps)
  std::vector<std::string> results;  ///< result JSONs, one per method
  std::vector<std::string> preds;    ///< prediction folders of the plots (default: the results' pred paths)
  std::vector<std::string> published;  ///< published tables: names (seed-table1, ...) or JSON files
  std::string out;                   ///< output folder
  std::string images;                ///< extra PNGs, comma-separated
  std::string title = "lipbench report";
  std::string sequences;             ///< sequences to plot, comma-separated
  std::string layout;                ///< "", "ablation-refs", "stages" / "ablation-stages"
  int plots = 2;                     ///< plots when `sequences` is empty
  int bootstrap = 1000;              ///< bootstrap resamples (0 = none)
  uint64_t seed = 12345;
  bool latex = false, heatmaps = false, dtw = true;
  /// Also an "As printed" section in report.md and report.html: each result's metrics in the scale
  /// its preset's paper prints them (pipeline/printed_scale.hpp). A result without a protocol
  /// block is an InputError naming the file.
  bool as_printed = false;
  /// The interactive viewer in report.html (needs e.data; pipeline/report_viewer.hpp). Its notes
  /// (what it shows, its size, what was left out) go to on_note.
  ViewerOptions viewer;
  bool viewer_given = false;  ///< viewer.sequences was given (then e.data is required)
  std::function<void(const std::string&)> on_note;  ///< "wrote <png>" as figures are drawn (may be empty)
};

struct ReportFolder {
  size_t methods = 0;  ///< results in the tables
  size_t figures = 0;  ///< figures in the report
  std::vector<std::string> warnings;  ///< e.g. the methods' models differ in first_token (reports::ReportFiles)
  std::string as_printed_markdown;    ///< with ReportRequest::as_printed: the section added to report.md
  std::vector<std::string> viewer;    ///< the sequences in report.html's viewer
  size_t viewer_bytes = 0;            ///< its data in the page (reports/viewer.hpp)
};

/// \throw InputError / FormatError naming the file or flag
ReportFolder write_report_folder(ReportRequest r);

}  // namespace lipbench::pipeline
