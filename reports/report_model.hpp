#pragma once
/// \file report_model.hpp
/// What `build_report` renders, as plain data: the methods (rows) with their summary values and
/// sequences, the metric columns, the best row per column, the bootstrap CIs, the per-subject
/// means, the provenance lines, the published rows and the ablation table. build_report
/// (report.cpp) reads the result JSONs into it; the renderers turn it into one markup each
/// without computing anything: render_md.cpp, render_html.cpp, render_tex.cpp.
///
///   ReportModel m = ...;                            // report.cpp: report_model(results, opt)
///   std::string md = render_markdown(m), html = render_html(m), tex = render_latex(m);
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "reports/ablation_table.hpp"
#include "reports/report.hpp"
#include "reports/tables.hpp"

namespace lipbench::reports {

/// One sequence of a method: its per-sequence metric values (metric → value in the metric's unit).
struct ReportSequence {
  std::string id, subject;
  int64_t frames = 0, dropped = 0;
  std::map<std::string, double> values;
};

/// One method (a row of the summary): a result file.
struct ReportMethod {
  std::string name;   ///< display name, made unique ("ridge (2)")
  std::string path;   ///< the result file
  const nlohmann::json* result = nullptr;  ///< its JSON (for metrics.json's unit/dialect fields)
  std::map<std::string, double> summary;   ///< metric → value in the metric's unit
  std::vector<ReportSequence> sequences;
  /// (key, value) lines: result file, version, data, predictions, per-metric dialect, warnings
  std::vector<std::pair<std::string, std::string>> provenance;
  /// The model behind the predictions, from the result's "prediction_provenance" (predictions
  /// made by `lipbench run`); all empty when the result has none.
  std::string first_token, model_sha256, model;
};

/// Mean of the per-sequence values of one subject's sequences, for one method.
struct SubjectRow {
  std::string method, subject;
  size_t n = 0;                        ///< sequences
  std::map<std::string, double> mean;  ///< metric → value (only metrics some sequence has)
};

/// A PNG to embed: caption, the file name the Markdown links, the bytes the HTML embeds.
struct ReportFigure {
  std::string caption, file_name, png;
};

struct ReportModel {
  std::string title;
  std::vector<std::string> metrics;    ///< columns: metric names in metric_table() order
  std::vector<ReportMethod> methods;   ///< rows of the summary, in the order given
  std::map<std::string, size_t> best;  ///< metric → index of the best method (only with ≥ 2 values)
  /// method → metric → 95 % bootstrap CI {low, high} (mean-over-sequences metrics, ≥ 2 sequences)
  std::map<std::string, std::map<std::string, std::pair<double, double>>> ci;
  int bootstrap = 0;   ///< resamples behind `ci`
  uint64_t seed = 0;   ///< their seed
  std::vector<SubjectRow> subjects;
  /// A result's "breakdown" (3D MEAD: by emotion and by intensity), method by method; empty when
  /// no result has one (the report is then as before).
  std::vector<std::pair<std::string, BreakdownRow>> breakdown;
  std::vector<PublishedTable> published;
  std::optional<AblationTable> ablation;  ///< with a --layout
  std::vector<ReportFigure> figures;
  std::string viewer_html;  ///< the viewer's section of the HTML (reports/viewer.hpp), "" = none
  /// Methods scored on a different set of sequences than the method with the most (marked †
  /// in the summary): their means are not comparable. `coverage_note` explains it ("" when all agree).
  std::vector<bool> different_set;
  std::string coverage_note;
  /// "Models: `a` first_token style, sha256 0123456789ab; ..." when some result records its model
  /// (prediction_provenance), else "". `first_token_note` flags methods whose models differ in
  /// first_token (two versions of the Imitator code, docs/MODEL.md), else "".
  std::string model_note, first_token_note;

  /// The summary's row name: the method's name, with " †" when it was scored on a different set.
  std::string row_name(size_t row) const {
    return methods[row].name + (row < different_set.size() && different_set[row] ? " †" : "");
  }

  bool is_best(const std::string& metric, size_t row) const {
    auto it = best.find(metric);
    return it != best.end() && it->second == row;
  }
};

std::string render_markdown(const ReportModel& m);
std::string render_html(const ReportModel& m);
/// The booktabs summary table (report.tex).
std::string render_latex(const ReportModel& m);

}  // namespace lipbench::reports
