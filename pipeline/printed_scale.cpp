#include "pipeline/printed_scale.hpp"

#include <sstream>

#include "core/error.hpp"
#include "core/strings.hpp"
#include "pipeline/evaluate.hpp"
#include "pipeline/peer_sources.hpp"
#include "reports/escape.hpp"
#include "reports/tables.hpp"

namespace lipbench::pipeline {
namespace {

using namespace peer;  // the repositories and commits (pipeline/peer_sources.hpp)

// The facts behind each row are in docs/METRICS.md, "The paper's printed scale" (which
// tests/pipeline/printed_scale_test.cpp checks against this table).
std::vector<PrintedScale> make_scales() {
  std::vector<PrintedScale> out;
  auto add = [&](PrintedScale s) { out.push_back(std::move(s)); };

  // Imitator: test_model_voca.py writes the mean of running means of per-sequence values that
  // Custom_errors computes in mm (×1000 of the metre vertices); lipbench's values are in mm too.
  const char* imitator_note =
      "the column header of the supplement's Tab. 1 and 2 (no unit printed; the script's values are mm); the main "
      "paper's tables not read";
  for (const auto& [metric, label] : std::vector<std::pair<const char*, const char*>>{
           {"lip_max", "Lip-max (mm)"}, {"l2_lip_imitator", "L2^lip (mm)"}, {"l2_face", "L2^face (mm)"}}) {
    PrintedScale s;
    s.protocol = "imitator-vocaset";
    s.metric = metric;
    s.factor = 1;
    s.label = label;
    s.printed_by = "Imitator";
    s.paper = "Imitator (Thambiraja et al., ICCV 2023), supplement";
    s.table = "Tab. 1-2 of the supplement, the script's mean of running means";
    s.label_verified = true;
    s.label_note = imitator_note;
    s.source = src(kImitator, "imitator/test/test_model_voca.py", kImitatorCommit);
    s.running_mean = true;
    add(s);
  }

  // CodeTalker: main/cal_metric.py prints '{:.4e}' of the raw values, in the data files' unit
  // squared (VOCASET: m^2; BIWI: its processed files' own unit, not mm); the table prints the
  // mantissa of a power of ten.
  auto codetalker = [&](const char* protocol, const char* metric, double factor, const char* label, const char* table,
                        const char* note) {
    PrintedScale s;
    s.protocol = protocol;
    s.metric = metric;
    s.factor = factor;
    s.label = label;
    s.printed_by = "CodeTalker";
    s.paper = "CodeTalker (Xing et al., CVPR 2023)";
    s.table = table;
    s.label_verified = false;
    s.label_note = note;
    s.source = src(kCodeTalker, "main/cal_metric.py", kCodeTalkerCommit);
    add(s);
  };
  codetalker("codetalker-biwi", "lve_codetalker", 1e4, "LVE x10^-4", "Table 1, BIWI-Test-A",
             "not read in the paper; copies of later papers' BIWI-Test-A tables head the column 'LVE (x10^-4 mm)', "
             "and paperswithcode.com lists CodeTalker's BIWI LVE as 4.7914 (the script's 4.7914e-4)");
  codetalker("codetalker-biwi", "fdd_codetalker", 1e5, "FDD x10^-5", "Table 1, BIWI-Test-A",
             "not read in the paper; copies of later papers' BIWI-Test-A tables head the column 'FDD (x10^-5 mm)', "
             "and paperswithcode.com lists CodeTalker's BIWI FDD as 4.1170");
  codetalker("codetalker-vocaset", "lve_codetalker", 1e5, "LVE x10^-5", "Table 1, VOCA-Test",
             "not read in the paper; a leaderboard copy of it (wizwand.com) heads the VOCASET column 'LVE (x10^-5mm)' "
             "with CodeTalker's 3.9445");
  codetalker("codetalker-vocaset", "fdd_codetalker", 1e7, "FDD x10^-7", "Table 1, VOCA-Test",
             "not read in the paper or in a copy of its table: the scale is unconfirmed");

  // Rows printed as the script or function computes them (factor 1), whose paper's table
  // header was not read: one row per (metric, label), the rest shared by the preset.
  using Labels = std::vector<std::pair<const char*, const char*>>;
  auto unscaled = [&](const char* protocol, const Labels& labels, const PrintedScale& common) {
    for (const auto& [metric, label] : labels) {
      PrintedScale s = common;
      s.protocol = protocol;
      s.metric = metric;
      s.factor = 1;
      s.label = label;
      s.label_verified = false;
      add(s);
    }
  };

  // FaceDiffuser: compute_objective_metrics.py prints '{:.4e}' of the raw values (files' units).
  PrintedScale fd;
  fd.printed_by = "FaceDiffuser's compute_objective_metrics.py";
  fd.paper = "FaceDiffuser (Stan et al., MIG 2023)";
  fd.table = "the script's output ('{:.4e}', the files' units)";
  fd.label_note = "the script's print label; the paper's table header (its scale) not read";
  fd.source = src(kFaceDiffuser, "evaluation/compute_objective_metrics.py", kFaceDiffuserCommit);
  unscaled("facediffuser",
           Labels{{"lve_codetalker", "Lip Vertex Error"},
                  {"fdd_codetalker", "FDD"},
                  {"fdd_abs", "ABS FDD"},
                  {"mve_pooled", "Mean Vertex Error"}},
           fd);

  // 3DiFACE: Custom_errors returns mm (or mm^2); the repository calls none of these functions.
  PrintedScale d3;
  d3.printed_by = "3DiFACE's Custom_errors";
  d3.paper = "3DiFACE (Thambiraja et al., 2023)";
  d3.table = "the value Custom_errors returns";
  d3.label_note = "the function's name in losses.py; the paper's table header not read";
  d3.source = src(k3DiFACE, "face_animation_model/utils/losses.py", k3DiFACECommit);
  unscaled("3diface",
           Labels{{"lip_sync", "compute_dtw_w_lip_dist (mm)"},
                  {"lip_max", "lip_sync_metric_l2 (mm)"},
                  {"l2_lip_imitator", "compute_masked_error_in_mm (mm)"},
                  {"l2_face", "error_in_mm (mm)"},
                  {"lve_3diface", "lip_sync_metric (mm^2)"},
                  {"dtw_face_3diface", "compute_dtw_full_seq (mm)"},
                  {"lip_distance_bias", "lip_distance_metric (mm)"}},
           d3);

  // ProbTalk3D: evaluation.py logs '{:.4e}' of the raw values (FLAME vertices: metres, m^2).
  PrintedScale pt;
  pt.printed_by = "ProbTalk3D's evaluation.py";
  pt.paper = "ProbTalk3D (Wu et al., MIG 2024)";
  pt.table = "the script's log ('{:.4e}', metres)";
  pt.label_note = "the script's log label; the paper's table header (its scale) not read";
  pt.source = src(kProbTalk3D, "evaluation.py", "c7d157a6a17676f15414912acc93075bf7e9e981");
  unscaled("probtalk3d", Labels{{"mve_pooled", "MVE"}, {"lve_codetalker", "LVE"}, {"fdd_codetalker", "FDD"}}, pt);

  PrintedScale t;
  t.protocol = "torchmetrics";
  t.metric = "lve_codetalker";
  t.factor = 1;
  t.label = "LipVertexError";
  t.printed_by = "torchmetrics' LipVertexError.compute()";
  t.paper = "";
  t.table = "the tensor compute() returns (the inputs' unit squared)";
  t.label_verified = true;
  t.label_note = "the module's class name; a library, no paper table";
  t.source = src(kTorchmetrics, "src/torchmetrics/multimodal/lve.py", kTorchmetricsCommit);
  add(t);
  return out;
}

std::optional<double> number_at(const nlohmann::json& j, const char* key) {
  if (j.is_object() && j.contains(key) && j[key].is_number()) return j[key].get<double>();
  return std::nullopt;
}

}  // namespace

const std::vector<PrintedScale>& printed_scales() {
  static const std::vector<PrintedScale> table = make_scales();
  return table;
}

std::vector<const PrintedScale*> printed_scales_of(const std::string& protocol) {
  std::vector<const PrintedScale*> out;
  for (const auto& s : printed_scales())
    if (s.protocol == protocol) out.push_back(&s);
  return out;
}

std::string printed_label(const PrintedScale& s) {
  std::string where = s.printed_by;
  // A paper's table is named ("Table 1, BIWI-Test-A"); a script's output is described by printed_by.
  if (!s.paper.empty() && s.table.rfind("Tab", 0) == 0) where += ", " + s.table;
  return s.label + " (as printed by " + where + (s.label_verified ? "" : "; label not verified") + ")";
}

void require_protocol_for_as_printed(const std::string& protocol, const std::string& option) {
  if (protocol.empty())
    throw OptionError(option, "needs " + option_ref("protocol") + " NAME: the printed scale is one paper's (" + protocol_names_text() +
                               "; docs/METRICS.md \"The paper's printed scale\")");
}

std::vector<PrintedValue> as_printed_values(const nlohmann::json& result, const std::string& source) {
  if (!result.is_object() || !result.contains("protocol") || !result["protocol"].is_object() ||
      !result["protocol"].contains("name") || !result["protocol"]["name"].is_string())
    throw InputError(source, "has no protocol block: the printed scale is one paper's (evaluate with " + option_ref("protocol") + " NAME; "
                             "docs/METRICS.md \"The paper's printed scale\")");
  const nlohmann::json& p = result["protocol"];
  const std::string name = p["name"].get<std::string>();
  const std::vector<const PrintedScale*> rows = printed_scales_of(name);
  if (rows.empty()) throw InputError(source, "protocol '" + name + "' has no printed scale");
  const nlohmann::json none;
  const nlohmann::json& metrics = result.contains("metrics") ? result["metrics"] : none;
  std::vector<PrintedValue> out;
  for (const PrintedScale* s : rows) {
    if (!metrics.is_object() || !metrics.contains(s->metric)) continue;
    PrintedValue v;
    v.scale = s;
    std::optional<double> x, lo, hi;
    if (s->running_mean) {
      const nlohmann::json* rm = p.contains("imitator_running_mean") && p["imitator_running_mean"].contains(s->metric)
                                     ? &p["imitator_running_mean"][s->metric]
                                     : nullptr;
      if (rm) {
        x = number_at(*rm, "in_sequence_order");
        lo = number_at(*rm, "min_over_orders");
        hi = number_at(*rm, "max_over_orders");
      }
    } else {
      x = number_at(metrics[s->metric], "value");
    }
    if (x) v.value = *x * s->factor;
    if (lo) v.min_over_orders = *lo * s->factor;
    if (hi) v.max_over_orders = *hi * s->factor;
    out.push_back(v);
  }
  return out;
}

void add_as_printed(nlohmann::json& result) {
  if (!result.is_object() || !result.contains("protocol") || !result["protocol"].is_object()) return;
  // A preset without rows here (tests/pipeline/printed_scale_test.cpp fails for it) adds nothing.
  if (printed_scales_of(result["protocol"].value("name", "")).empty()) return;
  for (const PrintedValue& v : as_printed_values(result, "result")) {
    const PrintedScale& s = *v.scale;
    nlohmann::json a = {{"value", v.value ? nlohmann::json(*v.value) : nlohmann::json(nullptr)},
                        {"factor", s.factor},
                        {"label", s.label},
                        {"printed_by", s.printed_by},
                        {"paper", s.paper.empty() ? nlohmann::json(nullptr) : nlohmann::json(s.paper)},
                        {"table", s.table},
                        {"label_verified", s.label_verified},
                        {"label_note", s.label_note},
                        {"source", s.source},
                        {"of", s.running_mean ? "protocol.imitator_running_mean." + s.metric + ".in_sequence_order"
                                              : "metrics." + s.metric + ".value"}};
    if (s.running_mean) {
      a["min_over_orders"] = v.min_over_orders ? nlohmann::json(*v.min_over_orders) : nlohmann::json(nullptr);
      a["max_over_orders"] = v.max_over_orders ? nlohmann::json(*v.max_over_orders) : nlohmann::json(nullptr);
    }
    result["metrics"][s.metric]["as_printed"] = std::move(a);
  }
}

std::string as_printed_text(const std::vector<PrintedValue>& values, const std::string& protocol) {
  std::ostringstream s;
  s << "as printed (--protocol " << protocol << "; docs/METRICS.md \"The paper's printed scale\"):\n";
  for (const PrintedValue& v : values) {
    s << format_string("%-16s %14s  %s", v.scale->metric.c_str(), v.value ? reports::format_value(*v.value).c_str() : "–",
                       printed_label(*v.scale).c_str());
    if (v.min_over_orders && v.max_over_orders)
      s << format_string("; %s to %s over sequence orders", reports::format_value(*v.min_over_orders).c_str(),
                         reports::format_value(*v.max_over_orders).c_str());
    s << '\n';
  }
  return s.str();
}

namespace {

std::string shown_value(const PrintedValue& v) {
  std::string value = v.value ? reports::format_value(*v.value) : "–";
  if (v.min_over_orders && v.max_over_orders)
    value += " (" + reports::format_value(*v.min_over_orders) + " to " + reports::format_value(*v.max_over_orders) +
             " over orders)";
  return value;
}

std::string paper_and_table(const PrintedScale& p) { return p.paper.empty() ? p.table : p.paper + ", " + p.table; }

constexpr const char* kAsPrintedIntro =
    "lipbench's values in the scale the preset's paper or script prints them (docs/METRICS.md, \"The paper's printed "
    "scale\"); the tables above keep lipbench's units.";

}  // namespace

std::string as_printed_markdown(const std::vector<std::pair<std::string, std::vector<PrintedValue>>>& methods) {
  std::ostringstream s;
  s << "\n## As printed\n\n" << kAsPrintedIntro << "\n\n"
    << "| method | metric | as printed | label | paper, table |\n|---|---|---|---|---|\n";
  for (const auto& [method, values] : methods)
    for (const PrintedValue& v : values)
      s << "| " << reports::md_escape(method) << " | " << v.scale->metric << " | " << shown_value(v) << " | "
        << reports::md_escape(printed_label(*v.scale)) << " | " << reports::md_escape(paper_and_table(*v.scale)) << " |\n";
  return s.str();
}

std::string as_printed_html(const std::vector<std::pair<std::string, std::vector<PrintedValue>>>& methods) {
  using reports::html_escape;
  std::ostringstream s;
  s << "<section><h2>As printed</h2><p>" << html_escape(kAsPrintedIntro) << "</p>\n<table><thead><tr><th>method</th>"
    << "<th>metric</th><th>as printed</th><th>label</th><th>paper, table</th></tr></thead><tbody>\n";
  for (const auto& [method, values] : methods)
    for (const PrintedValue& v : values)
      s << "<tr><td>" << html_escape(method) << "</td><td>" << html_escape(v.scale->metric) << "</td><td>"
        << html_escape(shown_value(v)) << "</td><td>" << html_escape(printed_label(*v.scale)) << "</td><td>"
        << html_escape(paper_and_table(*v.scale)) << "</td></tr>\n";
  s << "</tbody></table></section>\n";
  return s.str();
}

}  // namespace lipbench::pipeline
