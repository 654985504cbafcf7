#include "reports/ablation_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/error.hpp"
#include "metrics/sequence_scorer.hpp"
#include "reports/escape.hpp"

namespace lipbench::reports {
namespace {

const char* kStageOrder[] = {"initial", "style", "basis"};
// The labels `lipbench ablate` has always printed (the report printed "style code" / "motion
// basis" before it used this file).
const char* kStageLabel[] = {"initial style", "after stage 1 (style)", "after stage 2 (style + basis)"};

int stage_index(const std::string& s) {
  for (int i = 0; i < 3; ++i)
    if (s == kStageOrder[i]) return i;
  return -1;
}

/// Column headers of the report's tables, per markup (same order as ablation_columns()).
struct ColumnMarkup {
  const char* md;
  const char* html;
  const char* tex;
};
const ColumnMarkup kColumnMarkup[] = {
    {"Lip-Sync ↓ (mm)", "Lip-Sync ↓ (mm)", "Lip-Sync $\\downarrow$"},
    {"Lip-max ↓ (mm)", "Lip-max ↓ (mm)", "Lip-max $\\downarrow$"},
    {"L2^lip ↓ (mm)", "L<sub>2</sub><sup>lip</sup> ↓ (mm)", "$L_2^{lip}$ $\\downarrow$"},
    {"L2^face ↓ (mm)", "L<sub>2</sub><sup>face</sup> ↓ (mm)", "$L_2^{face}$ $\\downarrow$"},
};

std::string fixed(double v, int digits) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

/// The report's rule: row index of the first lowest value per column.
std::vector<size_t> first_lowest(const AblationTable& t) {
  std::vector<size_t> best(ablation_metrics().size(), 0);
  for (size_t c = 0; c < best.size(); ++c)
    for (size_t r = 1; r < t.rows.size(); ++r)
      if (t.rows[r].values.at(ablation_metrics()[c]) < t.rows[best[c]].values.at(ablation_metrics()[c])) best[c] = r;
  return best;
}

std::string row_header(const AblationTable& t, bool capital) {
  if (t.kind == "refs") return capital ? "Reference sequences" : "reference sequences";
  return capital ? "Adaptation stage" : "adaptation stage";
}

}  // namespace

const std::vector<AblationColumn>& ablation_columns() {
  static const std::vector<AblationColumn> c = {
      {"lip_sync", "Lip-Sync"}, {"lip_max", "Lip-max"}, {"l2_lip_imitator", "L2^lip"}, {"l2_face", "L2^face"}};
  return c;
}

const std::vector<std::string>& ablation_metrics() {
  static const std::vector<std::string> m = [] {
    std::vector<std::string> v;
    for (const auto& c : ablation_columns()) v.push_back(c.metric);
    return v;
  }();
  return m;
}

std::string ablation_label(const nlohmann::json& a) {
  if (a.is_object() && a.value("kind", "") == "refs" && a.contains("refs") && a["refs"].is_number_integer() &&
      a["refs"].get<int64_t>() >= 1) {
    const int64_t n = a["refs"].get<int64_t>();
    return std::to_string(n) + (n == 1 ? " reference sequence" : " reference sequences");
  }
  if (a.is_object() && a.value("kind", "") == "stages" && a.contains("stage") && a["stage"].is_string() &&
      stage_index(a["stage"].get<std::string>()) >= 0)
    return kStageLabel[stage_index(a["stage"].get<std::string>())];
  throw InputError(InputName("ablation result"), "not an ablation variant: " + a.dump());
}

AblationTable build_ablation_table(const std::vector<AblationSource>& results, const std::string& layout_arg,
                                   AblationRowOrder order) {
  // "ablation-stages" is accepted as a spelling of "stages" (and "refs" of "ablation-refs").
  const std::string layout = layout_arg == "ablation-stages" ? "stages" : layout_arg == "refs" ? "ablation-refs" : layout_arg;
  if (layout != "ablation-refs" && layout != "stages")
    throw OptionError("layout", "unknown layout '" + layout_arg + "' (valid: ablation-refs, stages)");
  if (results.empty()) throw OptionError("results", "no result files");
  const std::string kind = layout == "ablation-refs" ? "refs" : "stages";
  AblationTable t;
  t.kind = kind;
  t.layout = layout;
  for (const auto& r : results) {
    const nlohmann::json& j = *r.result;
    if (!j.is_object() || !j.contains("ablation") || !j["ablation"].is_object() || !j["ablation"].contains("kind"))
      throw FormatError(r.path, "no \"ablation\" field ({\"kind\": \"" + kind +
                                    "\", ...}, written by `lipbench ablate`): " + option_ref("layout") + " " + layout +
                                    " needs it in every result");
    const nlohmann::json& a = j["ablation"];
    if (!a["kind"].is_string() || a["kind"].get<std::string>() != kind)
      throw FormatError(r.path, "\"ablation\" is of kind " + a["kind"].dump() + ", " + option_ref("layout") + " " + layout + " needs \"" +
                                    kind + "\"");
    AblationRow row;
    row.source = r.path;
    row.ablation = a;
    if (kind == "refs") {
      if (!a.contains("refs") || !a["refs"].is_number_integer() || a["refs"].get<int64_t>() < 1 ||
          a["refs"].get<int64_t>() > 1000000)
        throw FormatError(r.path, "\"ablation\".\"refs\" must be a whole number ≥ 1");
      row.refs = static_cast<int>(a["refs"].get<int64_t>());
    } else {
      if (!a.contains("stage") || !a["stage"].is_string() || stage_index(a["stage"].get<std::string>()) < 0)
        throw FormatError(r.path, "\"ablation\".\"stage\" must be \"initial\", \"style\" or \"basis\", got " +
                                      (a.contains("stage") ? a["stage"].dump() : std::string("nothing")));
      row.stage = a["stage"].get<std::string>();
    }
    row.label = ablation_label(a);
    if (!j.contains("metrics") || !j["metrics"].is_object())
      throw FormatError(r.path, "not a lipbench result JSON (no \"metrics\" object)");
    for (const auto& m : ablation_metrics()) {
      const nlohmann::json& ms = j["metrics"];
      if (!ms.contains(m) || !ms[m].is_object() || !ms[m].contains("value") || !ms[m]["value"].is_number())
        throw FormatError(r.path, "metric '" + m + "' (a column of " + option_ref("layout") + " " + layout +
                                      ") has no numeric value: evaluate with " + option_ref("metrics") + " all");
      row.values[m] = ms[m]["value"].get<double>();
    }
    if (j.contains("sequences") && j["sequences"].is_array()) row.sequences = j["sequences"].size();
    for (const auto& o : t.rows)
      if (o.label == row.label)
        throw FormatError(r.path, "repeats the row '" + row.label + "' of " + o.source);
    t.rows.push_back(std::move(row));
  }
  if (order == AblationRowOrder::sorted)
    std::stable_sort(t.rows.begin(), t.rows.end(), [](const AblationRow& x, const AblationRow& y) {
      return x.refs != y.refs ? x.refs < y.refs : stage_index(x.stage) < stage_index(y.stage);
    });
  return t;
}

// ------------------------------------------------------------------------------ report renderers

std::string ablation_caption(const AblationTable& t) {
  return t.kind == "refs" ? "Style adaptation vs. number of reference sequences (layout of the Imitator paper's Table 1)"
                          : "Style adaptation by stage (layout of the Imitator paper's Table 2)";
}

std::string ablation_markdown(const AblationTable& t) {
  std::ostringstream s;
  const auto best = first_lowest(t);
  s << "| " << row_header(t, false) << " |";
  for (const auto& c : kColumnMarkup) s << ' ' << c.md << " |";
  s << "\n|---|";
  for (size_t c = 0; c < ablation_metrics().size(); ++c) s << "---:|";
  s << '\n';
  for (size_t r = 0; r < t.rows.size(); ++r) {
    s << "| " << md_escape(t.rows[r].label) << " |";
    for (size_t c = 0; c < ablation_metrics().size(); ++c) {
      const std::string v = fixed(t.rows[r].values.at(ablation_metrics()[c]), 3);
      s << ' ' << (best[c] == r && t.rows.size() > 1 ? "**" + v + "**" : v) << " |";
    }
    s << '\n';
  }
  s << "\n" << ablation_caption(t) << ". L2^lip is `l2_lip_imitator` (Imitator's lip error averaged over all V), "
    << "as the Imitator paper's tables print it; best value per column in bold.\n";
  return s.str();
}

std::string ablation_html(const AblationTable& t) {
  std::ostringstream h;
  const auto best = first_lowest(t);
  h << "<table class=\"ablation\">\n<tr><th>" << row_header(t, false) << "</th>";
  for (size_t c = 0; c < ablation_metrics().size(); ++c)
    h << "<th title=\"" << html_escape(ablation_metrics()[c] + ": " + metrics::metric_info(ablation_metrics()[c]).description)
      << "\">" << kColumnMarkup[c].html << "</th>";
  h << "</tr>\n";
  for (size_t r = 0; r < t.rows.size(); ++r) {
    h << "<tr><td title=\"" << html_escape(t.rows[r].source) << "\">" << html_escape(t.rows[r].label) << "</td>";
    for (size_t c = 0; c < ablation_metrics().size(); ++c) {
      const std::string v = fixed(t.rows[r].values.at(ablation_metrics()[c]), 3);
      h << "<td class=\"num\">" << (best[c] == r && t.rows.size() > 1 ? "<b>" + v + "</b>" : v) << "</td>";
    }
    h << "</tr>\n";
  }
  h << "</table>\n<p class=\"note\">L<sub>2</sub><sup>lip</sup> is <code>l2_lip_imitator</code> (Imitator's lip error "
       "averaged over all V), as the Imitator paper's tables print it; best value per column in bold.</p>\n";
  return h.str();
}

std::string ablation_csv(const AblationTable& t) {
  std::ostringstream s;
  s << (t.kind == "refs" ? "refs" : "stage") << ",label";
  for (const auto& m : ablation_metrics()) s << ',' << m << "_mm";
  s << ",result\n";
  char b[64];
  for (const auto& r : t.rows) {
    s << (t.kind == "refs" ? std::to_string(r.refs) : r.stage) << ',' << csv_field(r.label);
    for (const auto& m : ablation_metrics()) {
      std::snprintf(b, sizeof b, "%.17g", r.values.at(m));
      s << ',' << b;
    }
    s << ',' << csv_field(r.source) << '\n';
  }
  return s.str();
}

std::string ablation_latex(const AblationTable& t) {
  std::ostringstream s;
  const auto best = first_lowest(t);
  s << "% " << ablation_caption(t) << "; values in mm. Needs \\usepackage{booktabs}.\n"
    << "\\begin{table}[t]\n\\centering\n\\begin{tabular}{l" << std::string(ablation_metrics().size(), 'r') << "}\n\\toprule\n"
    << row_header(t, true);
  for (const auto& c : kColumnMarkup) s << " & " << c.tex;
  s << " \\\\\n\\midrule\n";
  for (size_t r = 0; r < t.rows.size(); ++r) {
    s << tex_escape(t.rows[r].label);
    for (size_t c = 0; c < ablation_metrics().size(); ++c) {
      const std::string v = fixed(t.rows[r].values.at(ablation_metrics()[c]), 3);
      s << " & " << (best[c] == r && t.rows.size() > 1 ? "\\textbf{" + v + "}" : v);
    }
    s << " \\\\\n";
  }
  s << "\\bottomrule\n\\end{tabular}\n\\caption{" << tex_escape(ablation_caption(t)) << " (mm).}\n\\end{table}\n";
  return s.str();
}

// ------------------------------------------------------------------------------ ablate's files

AblationFiles ablation_table_files(const std::string& kind, const std::vector<nlohmann::json>& results,
                                   const nlohmann::json& provenance) {
  if (kind != "refs" && kind != "stages") throw InputError(InputName("ablation kind"), "unknown kind '" + kind + "' (refs, stages)");
  if (!provenance.is_object() || !provenance.contains("subject") || !provenance["subject"].is_string())
    throw InputError(InputName("ablation provenance"), "needs a \"subject\"");
  std::vector<AblationSource> sources;
  for (size_t i = 0; i < results.size(); ++i) {
    const nlohmann::json& r = results[i];
    std::string name = r.is_object() && r.contains("method") && r["method"].is_string() ? r["method"].get<std::string>()
                                                                                          : "result " + std::to_string(i + 1);
    sources.push_back({std::move(name), &r});
  }
  AblationTable t = build_ablation_table(sources, kind == "refs" ? "ablation-refs" : "stages", AblationRowOrder::as_given);
  const auto& cols = ablation_columns();

  // Every value within 1e-12 of its column's lowest is bold.
  std::map<std::string, double> lowest;
  for (const auto& c : cols)
    for (const auto& r : t.rows) {
      const double v = r.values.at(c.metric);
      if (!lowest.count(c.metric) || v < lowest[c.metric]) lowest[c.metric] = v;
    }
  const std::string head = row_header(t, true);
  std::string md = "| " + head + " |", sep = "|---|", csv = kind == "refs" ? "refs" : "stage";
  std::string tex = "\\begin{tabular}{l" + std::string(cols.size(), 'r') + "}\n\\toprule\n" + head;
  for (const auto& c : cols) {
    md += " " + c.title + " ↓ (mm) |";
    sep += "---|";
    csv += "," + c.metric + "_mm";
    const std::string title = c.title == "L2^lip" ? "$L_2^{lip}$" : c.title == "L2^face" ? "$L_2^{face}$" : c.title;
    tex += " & " + title + " $\\downarrow$";
  }
  md += "\n" + sep + "\n";
  csv += "\n";
  tex += " \\\\\n\\midrule\n";
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& r : t.rows) {
    md += "| " + r.label + " |";
    csv += kind == "refs" ? std::to_string(r.refs) : r.stage;
    tex += r.label;
    nlohmann::json values = nlohmann::json::object();
    for (const auto& c : cols) {
      const double v = r.values.at(c.metric);
      const bool b = std::abs(v - lowest[c.metric]) < 1e-12;
      md += std::string(" ") + (b ? "**" : "") + fixed(v, 3) + (b ? "**" : "") + " |";
      csv += "," + fixed(v, 6);
      tex += std::string(" & ") + (b ? "\\textbf{" : "") + fixed(v, 3) + (b ? "}" : "");
      values[c.metric] = v;
    }
    md += "\n";
    csv += "\n";
    tex += " \\\\\n";
    rows.push_back({{"label", r.label}, {"ablation", r.ablation}, {"values", values}, {"sequences", r.sequences}});
  }
  tex += "\\bottomrule\n\\end{tabular}\n";
  md += "\nmm; " + std::to_string(t.rows.front().sequences) + " test sequences of " +
        provenance["subject"].get<std::string>() + "; L2^lip is `l2_lip_imitator` (METRICS.md). Best in bold.\n";
  nlohmann::json columns = nlohmann::json::array();
  for (const auto& c : cols) columns.push_back({{"metric", c.metric}, {"title", c.title}, {"unit", "mm"}, {"better", "lower"}});
  const nlohmann::json j = {{"kind", kind}, {"columns", columns}, {"rows", rows}, {"provenance", provenance}};
  return {md, csv, tex, j.dump(1) + "\n"};
}

}  // namespace lipbench::reports
