#include "reports/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "metrics/evaluate.hpp"
#include "reports/compare.hpp"
#include "reports/tables.hpp"

namespace lipbench::reports {

std::string base64(const std::string& bytes) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    uint32_t v = (static_cast<uint32_t>(static_cast<unsigned char>(bytes[i])) << 16) |
                 (static_cast<uint32_t>(static_cast<unsigned char>(bytes[i + 1])) << 8) |
                 static_cast<uint32_t>(static_cast<unsigned char>(bytes[i + 2]));
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += k[(v >> 6) & 63];
    out += k[v & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = static_cast<uint32_t>(static_cast<unsigned char>(bytes[i])) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<uint32_t>(static_cast<unsigned char>(bytes[i + 1])) << 8;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? k[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::pair<double, double> bootstrap_ci95(const std::vector<double>& values, int resamples, uint64_t seed) {
  if (values.empty()) return {std::nan(""), std::nan("")};
  if (values.size() == 1 || resamples <= 0) return {values[0], values[0]};
  std::mt19937_64 rng(seed);
  const size_t n = values.size();
  std::vector<double> means(static_cast<size_t>(resamples));
  for (auto& m : means) {
    double s = 0;
    for (size_t i = 0; i < n; ++i) s += values[static_cast<size_t>(rng() % n)];
    m = s / static_cast<double>(n);
  }
  std::sort(means.begin(), means.end());
  auto q = [&](double p) {
    double pos = p * static_cast<double>(means.size() - 1);
    size_t lo = static_cast<size_t>(std::floor(pos));
    size_t hi = std::min(lo + 1, means.size() - 1);
    double f = pos - static_cast<double>(lo);
    return means[lo] * (1 - f) + means[hi] * f;
  };
  return {q(0.025), q(0.975)};
}

std::string published_dir() {
  if (const char* env = std::getenv("LIPBENCH_PUBLISHED_DIR")) return env;
  return LIPBENCH_PUBLISHED_DIR;
}

PublishedTable read_published_table(const nlohmann::json& j, const std::string& path) {
  PublishedTable t;
  try {
    if (!j.is_object() || !j.contains("rows") || !j["rows"].is_array() || !j.contains("columns") || !j["columns"].is_object())
      throw FormatError(path, "not a published table (needs \"columns\" and \"rows\")");
    t.name = j.value("name", "");
    t.title = j.value("title", t.name);
    t.source = j.value("source", "");
    t.note = j.value("note", "");
    for (auto& [metric, header] : j["columns"].items()) {
      metrics::metric_info(metric);  // throws for an unknown metric name
      t.columns[metric] = header.get<std::string>();
    }
    for (const auto& r : j["rows"]) {
      if (!r.is_object() || !r.contains("method") || !r.contains("values") || !r["values"].is_object())
        throw FormatError(path, "a row needs \"method\" and \"values\"");
      std::map<std::string, double> vals;
      for (auto& [metric, v] : r["values"].items()) {
        if (!t.columns.count(metric)) throw FormatError(path, "row value '" + metric + "' is not a declared column");
        if (!v.is_number()) throw FormatError(path, "row value '" + metric + "' is not a number");
        vals[metric] = v.get<double>();
      }
      t.rows.emplace_back(r["method"].get<std::string>(), std::move(vals));
    }
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, std::string("malformed published table: ") + e.what());
  } catch (const FormatError&) {
    throw;
  } catch (const InputError& e) {
    throw FormatError(path, e.reason());
  }
  return t;
}

namespace {

struct Method {
  std::string name;
  std::string path;
  const nlohmann::json* j = nullptr;
  std::map<std::string, double> summary;
  struct Seq {
    std::string id, subject;
    int64_t frames = 0, dropped = 0;
    std::map<std::string, double> values;
  };
  std::vector<Seq> seqs;
};

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string md_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '|') o += "\\|";
    else o += c;
  }
  return o;
}

std::string tex_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '_': o += "\\_"; break;
      case '%': o += "\\%"; break;
      case '&': o += "\\&"; break;
      case '#': o += "\\#"; break;
      case '$': o += "\\$"; break;
      case '^': o += "\\^{}"; break;
      case '{': o += "\\{"; break;
      case '}': o += "\\}"; break;
      case '~': o += "\\~{}"; break;
      case '\\': o += "\\textbackslash{}"; break;
      default: o += c;
    }
  }
  return o;
}

bool is_better(const std::string& metric, double a, double b) {
  if (metrics::metric_info(metric).better == metrics::Better::kCloserToZero) return std::fabs(a) < std::fabs(b);
  return a < b;
}

/// Row index of the best value per metric over `rows` (only when there are ≥ 2 rows with a value).
std::map<std::string, size_t> best_rows(const std::vector<const std::map<std::string, double>*>& rows,
                                        const std::vector<std::string>& metrics) {
  std::map<std::string, size_t> best;
  for (const auto& m : metrics) {
    size_t b = std::numeric_limits<size_t>::max(), count = 0;
    for (size_t r = 0; r < rows.size(); ++r) {
      auto it = rows[r]->find(m);
      if (it == rows[r]->end() || !std::isfinite(it->second)) continue;
      ++count;
      if (b == std::numeric_limits<size_t>::max() || is_better(m, it->second, rows[b]->at(m))) b = r;
    }
    if (count >= 2) best[m] = b;
  }
  return best;
}

std::string json_scalar(const nlohmann::json& j, const char* key) {
  if (!j.is_object() || !j.contains(key)) return "–";
  const auto& v = j[key];
  if (v.is_null()) return "–";
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

/// Provenance lines (key, value) of one method.
std::vector<std::pair<std::string, std::string>> provenance_of(const Method& m, const std::vector<std::string>& metrics) {
  std::vector<std::pair<std::string, std::string>> p;
  const auto& j = *m.j;
  p.emplace_back("result file", m.path);
  if (j.contains("lipbench")) {
    p.emplace_back("lipbench version", json_scalar(j["lipbench"], "version"));
    p.emplace_back("command", json_scalar(j["lipbench"], "command"));
  }
  if (j.contains("data")) {
    const auto& d = j["data"];
    p.emplace_back("ground truth", json_scalar(d, "path") + " (layout " + json_scalar(d, "layout") + ", " +
                                       json_scalar(d, "fps") + " fps" +
                                       (d.contains("split") ? ", split " + json_scalar(d, "split") : std::string()) + ")");
    p.emplace_back("ground-truth sha256", json_scalar(d, "sha256") + " (" + json_scalar(d, "sha256_of") + ")");
  }
  if (j.contains("pred")) {
    const auto& q = j["pred"];
    p.emplace_back("predictions", json_scalar(q, "path") + " (" + json_scalar(q, "kind") + ", " + json_scalar(q, "fps") +
                                      " fps, condition " + json_scalar(q, "condition") + ")");
  }
  int64_t frames = 0, dropped = 0, max_dropped = 0;
  for (const auto& s : m.seqs) {
    frames += s.frames;
    dropped += s.dropped;
    max_dropped = std::max(max_dropped, s.dropped);
  }
  p.emplace_back("sequences / frames scored", std::to_string(m.seqs.size()) + " / " + std::to_string(frames));
  p.emplace_back("frames dropped by alignment", std::to_string(dropped) + " in total, at most " +
                                                    std::to_string(max_dropped) + " in one sequence");
  std::set<std::string> alignments;
  for (const auto& name : metrics) {
    if (!j["metrics"].contains(name)) continue;
    const auto& mm = j["metrics"][name];
    std::string line = "dialect " + json_scalar(mm, "dialect") + ", unit " + json_scalar(mm, "unit") + ", " +
                       json_scalar(mm, "aggregation") + ", better " + json_scalar(mm, "better");
    if (mm.contains("region") && mm["region"].is_object()) {
      const auto& r = mm["region"];
      line += "; region " + json_scalar(r, "name") + " (" + json_scalar(r, "size") + " vertices, de-duplicated from " +
              json_scalar(r, "deduplicated_from") + ", sha256 " + json_scalar(r, "sha256") + ", from " +
              json_scalar(r, "source") + ")";
    }
    if (mm.contains("lip_distance") && mm["lip_distance"].is_object()) {
      const auto& l = mm["lip_distance"];
      line += "; lip distance " + json_scalar(l, "kind") + " " + json_scalar(l, "upper") + "/" + json_scalar(l, "lower") +
              " (from " + json_scalar(l, "source") + ")";
    }
    if (mm.contains("alignment")) alignments.insert(json_scalar(mm, "alignment"));
    p.emplace_back(name, line);
  }
  for (const auto& a : alignments) p.emplace_back("alignment", a);
  if (j.contains("warnings") && j["warnings"].is_array())
    for (const auto& w : j["warnings"]) p.emplace_back("warning", w.is_string() ? w.get<std::string>() : w.dump());
  return p;
}

std::string read_binary(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot read the image");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

const char* kCss = R"(body{font-family:-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:2em auto;max-width:1340px;color:#222;padding:0 1em}
h1{font-size:1.7em}h2{margin-top:1.6em;border-bottom:1px solid #ddd;padding-bottom:.2em}
div.wide{overflow-x:auto;max-width:100%}table{border-collapse:collapse;margin:.6em 0;font-size:.85em}th,td{border:1px solid #ccc;padding:.3em .6em}
th{background:#f3f3f3}caption{text-align:left;font-weight:600;padding:.3em 0}td.num{text-align:right;font-variant-numeric:tabular-nums}tr.published td{color:#555;font-style:italic;background:#fafafa}
td.best{font-weight:bold}.ci{color:#666;font-size:.85em}details{margin:.6em 0}summary{cursor:pointer;font-weight:600}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{color:#555;font-size:.9em}
dl.prov{display:grid;grid-template-columns:max-content auto;gap:.2em 1em;font-size:.88em}dl.prov dt{font-weight:600}dl.prov dd{margin:0;word-break:break-all}
.note{color:#555;font-size:.9em})";

}  // namespace

const std::vector<std::string>& ablation_metrics() {
  static const std::vector<std::string> m = {"lip_sync", "lip_max", "l2_lip_imitator", "l2_face"};
  return m;
}

namespace {

const char* kStageOrder[] = {"initial", "style", "basis"};
const char* kStageLabel[] = {"initial style", "after stage 1 (style code)", "after stage 2 (motion basis)"};

int stage_index(const std::string& s) {
  for (int i = 0; i < 3; ++i)
    if (s == kStageOrder[i]) return i;
  return -1;
}

struct AblationColumn {
  const char* md;
  const char* html;
  const char* tex;
};
const AblationColumn kAblationColumns[] = {
    {"Lip-Sync ↓ (mm)", "Lip-Sync ↓ (mm)", "Lip-Sync $\\downarrow$"},
    {"Lip-max ↓ (mm)", "Lip-max ↓ (mm)", "Lip-max $\\downarrow$"},
    {"L2^lip ↓ (mm)", "L<sub>2</sub><sup>lip</sup> ↓ (mm)", "$L_2^{lip}$ $\\downarrow$"},
    {"L2^face ↓ (mm)", "L<sub>2</sub><sup>face</sup> ↓ (mm)", "$L_2^{face}$ $\\downarrow$"},
};

std::string fixed3(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.3f", v);
  return b;
}

/// Row index of the best (lowest) value per column.
std::vector<size_t> ablation_best(const AblationTable& t) {
  std::vector<size_t> best(ablation_metrics().size(), 0);
  for (size_t c = 0; c < best.size(); ++c)
    for (size_t r = 1; r < t.rows.size(); ++r)
      if (t.rows[r].values.at(ablation_metrics()[c]) < t.rows[best[c]].values.at(ablation_metrics()[c])) best[c] = r;
  return best;
}

std::string ablation_caption(const AblationTable& t) {
  return t.layout == "ablation-refs"
             ? "Style adaptation vs. number of reference sequences (layout of the seed's Table 1)"
             : "Style adaptation by stage (layout of the seed's Table 2)";
}

}  // namespace

AblationTable ablation_table(const std::vector<ReportInput>& results, const std::string& layout_arg) {
  // "ablation-stages" is accepted as a spelling of "stages" (and "refs" of "ablation-refs").
  const std::string layout = layout_arg == "ablation-stages" ? "stages" : layout_arg == "refs" ? "ablation-refs" : layout_arg;
  if (layout != "ablation-refs" && layout != "stages")
    throw InputError("--layout", "unknown layout '" + layout_arg + "' (valid: ablation-refs, stages)");
  if (results.empty()) throw InputError("--results", "no result files");
  const std::string kind = layout == "ablation-refs" ? "refs" : "stages";
  AblationTable t;
  t.layout = layout;
  for (const auto& r : results) {
    const nlohmann::json& j = r.result;
    if (!j.is_object() || !j.contains("ablation") || !j["ablation"].is_object() || !j["ablation"].contains("kind"))
      throw FormatError(r.path, "no \"ablation\" field ({\"kind\": \"" + kind +
                                    "\", ...}, written by `lipbench ablate`): --layout " + layout +
                                    " needs it in every result");
    const nlohmann::json& a = j["ablation"];
    if (!a["kind"].is_string() || a["kind"].get<std::string>() != kind)
      throw FormatError(r.path, "\"ablation\" is of kind " + a["kind"].dump() + ", --layout " + layout + " needs \"" +
                                    kind + "\"");
    AblationRow row;
    row.source = r.path;
    if (kind == "refs") {
      if (!a.contains("refs") || !a["refs"].is_number_integer() || a["refs"].get<int64_t>() < 1 ||
          a["refs"].get<int64_t>() > 1000000)
        throw FormatError(r.path, "\"ablation\".\"refs\" must be a whole number ≥ 1");
      row.refs = static_cast<int>(a["refs"].get<int64_t>());
      row.label = std::to_string(row.refs) + (row.refs == 1 ? " reference sequence" : " reference sequences");
    } else {
      if (!a.contains("stage") || !a["stage"].is_string() || stage_index(a["stage"].get<std::string>()) < 0)
        throw FormatError(r.path, "\"ablation\".\"stage\" must be \"initial\", \"style\" or \"basis\", got " +
                                      (a.contains("stage") ? a["stage"].dump() : std::string("nothing")));
      row.stage = a["stage"].get<std::string>();
      row.label = kStageLabel[stage_index(row.stage)];
    }
    if (!j.contains("metrics") || !j["metrics"].is_object())
      throw FormatError(r.path, "not a lipbench result JSON (no \"metrics\" object)");
    for (const auto& m : ablation_metrics()) {
      const nlohmann::json& ms = j["metrics"];
      if (!ms.contains(m) || !ms[m].is_object() || !ms[m].contains("value") || !ms[m]["value"].is_number())
        throw FormatError(r.path, "metric '" + m + "' (a column of --layout " + layout +
                                      ") has no numeric value: evaluate with --metrics all");
      row.values[m] = ms[m]["value"].get<double>();
    }
    for (const auto& o : t.rows)
      if (o.label == row.label)
        throw FormatError(r.path, "repeats the row '" + row.label + "' of " + o.source);
    t.rows.push_back(std::move(row));
  }
  std::stable_sort(t.rows.begin(), t.rows.end(), [](const AblationRow& x, const AblationRow& y) {
    return x.refs != y.refs ? x.refs < y.refs : stage_index(x.stage) < stage_index(y.stage);
  });
  return t;
}

std::string ablation_markdown(const AblationTable& t) {
  std::ostringstream s;
  const auto best = ablation_best(t);
  s << "| " << (t.layout == "ablation-refs" ? "reference sequences" : "adaptation stage") << " |";
  for (const auto& c : kAblationColumns) s << ' ' << c.md << " |";
  s << "\n|---|";
  for (size_t c = 0; c < ablation_metrics().size(); ++c) s << "---:|";
  s << '\n';
  for (size_t r = 0; r < t.rows.size(); ++r) {
    s << "| " << md_escape(t.rows[r].label) << " |";
    for (size_t c = 0; c < ablation_metrics().size(); ++c) {
      const std::string v = fixed3(t.rows[r].values.at(ablation_metrics()[c]));
      s << ' ' << (best[c] == r && t.rows.size() > 1 ? "**" + v + "**" : v) << " |";
    }
    s << '\n';
  }
  s << "\n" << ablation_caption(t) << ". L2^lip is `l2_lip_imitator` (Imitator's lip error averaged over all V), "
    << "as the seed's tables print it; best value per column in bold.\n";
  return s.str();
}

std::string ablation_html(const AblationTable& t) {
  std::ostringstream h;
  const auto best = ablation_best(t);
  h << "<table class=\"ablation\">\n<tr><th>"
    << (t.layout == "ablation-refs" ? "reference sequences" : "adaptation stage") << "</th>";
  for (size_t c = 0; c < ablation_metrics().size(); ++c)
    h << "<th title=\"" << html_escape(ablation_metrics()[c] + ": " + metrics::metric_info(ablation_metrics()[c]).description)
      << "\">" << kAblationColumns[c].html << "</th>";
  h << "</tr>\n";
  for (size_t r = 0; r < t.rows.size(); ++r) {
    h << "<tr><td title=\"" << html_escape(t.rows[r].source) << "\">" << html_escape(t.rows[r].label) << "</td>";
    for (size_t c = 0; c < ablation_metrics().size(); ++c) {
      const std::string v = fixed3(t.rows[r].values.at(ablation_metrics()[c]));
      h << "<td class=\"num\">" << (best[c] == r && t.rows.size() > 1 ? "<b>" + v + "</b>" : v) << "</td>";
    }
    h << "</tr>\n";
  }
  h << "</table>\n<p class=\"note\">L<sub>2</sub><sup>lip</sup> is <code>l2_lip_imitator</code> (Imitator's lip error "
       "averaged over all V), as the seed's tables print it; best value per column in bold.</p>\n";
  return h.str();
}

std::string ablation_csv(const AblationTable& t) {
  std::ostringstream s;
  s << (t.layout == "ablation-refs" ? "refs" : "stage") << ",label";
  for (const auto& m : ablation_metrics()) s << ',' << m << "_mm";
  s << ",result\n";
  auto csv_field = [](const std::string& x) {
    if (x.find_first_of(",\"\n") == std::string::npos) return x;
    std::string q = "\"";
    for (char c : x) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  };
  char b[64];
  for (const auto& r : t.rows) {
    s << (t.layout == "ablation-refs" ? std::to_string(r.refs) : r.stage) << ',' << csv_field(r.label);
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
  const auto best = ablation_best(t);
  s << "% " << ablation_caption(t) << "; values in mm. Needs \\usepackage{booktabs}.\n"
    << "\\begin{table}[t]\n\\centering\n\\begin{tabular}{l" << std::string(ablation_metrics().size(), 'r') << "}\n\\toprule\n"
    << (t.layout == "ablation-refs" ? "Reference sequences" : "Adaptation stage");
  for (const auto& c : kAblationColumns) s << " & " << c.tex;
  s << " \\\\\n\\midrule\n";
  for (size_t r = 0; r < t.rows.size(); ++r) {
    s << tex_escape(t.rows[r].label);
    for (size_t c = 0; c < ablation_metrics().size(); ++c) {
      const std::string v = fixed3(t.rows[r].values.at(ablation_metrics()[c]));
      s << " & " << (best[c] == r && t.rows.size() > 1 ? "\\textbf{" + v + "}" : v);
    }
    s << " \\\\\n";
  }
  s << "\\bottomrule\n\\end{tabular}\n\\caption{" << tex_escape(ablation_caption(t)) << " (mm).}\n\\end{table}\n";
  return s.str();
}

ReportFiles build_report(const std::vector<ReportInput>& results, const ReportOptions& opt) {
  if (results.empty()) throw InputError("--results", "no result files");
  std::vector<Method> methods;
  std::set<std::string> names_used;
  for (const auto& r : results) {
    Method m;
    m.path = r.path;
    m.j = &r.result;
    if (!r.result.is_object() || !r.result.contains("metrics") || !r.result["metrics"].is_object())
      throw FormatError(r.path, "not a lipbench result JSON (no \"metrics\" object)");
    m.name = r.method.empty() ? method_name(r.result) : r.method;
    std::string base = m.name;
    for (int k = 2; names_used.count(m.name); ++k) m.name = base + " (" + std::to_string(k) + ")";
    names_used.insert(m.name);
    for (auto& [k, v] : r.result["metrics"].items()) {
      if (!v.is_object() || !v.contains("value") || !v["value"].is_number())
        throw FormatError(r.path, "metric '" + k + "' has no numeric \"value\"");
      m.summary[k] = v["value"].get<double>();
    }
    if (r.result.contains("sequences") && r.result["sequences"].is_array())
      for (const auto& s : r.result["sequences"]) {
        Method::Seq q;
        q.id = s.value("id", "");
        q.subject = s.value("subject", "");
        q.frames = s.value("frames", int64_t{0});
        q.dropped = s.value("frames_dropped", int64_t{0});
        if (s.contains("metrics") && s["metrics"].is_object())
          for (auto& [k, v] : s["metrics"].items())
            if (v.is_number()) q.values[k] = v.get<double>();
        m.seqs.push_back(std::move(q));
      }
    methods.push_back(std::move(m));
  }
  // Metric columns: report order of metric_table(), only those some result has.
  std::vector<std::string> metrics;
  for (const auto& info : metrics::metric_table())
    if (std::any_of(methods.begin(), methods.end(), [&](const Method& m) { return m.summary.count(info.name) > 0; }))
      metrics.push_back(info.name);
  for (const auto& m : methods)
    for (const auto& [k, v] : m.summary) {
      try {
        metrics::metric_info(k);
      } catch (const Error&) {
        throw FormatError(m.path, "unknown metric '" + k + "'");
      }
    }

  // Bootstrap CIs per method and metric (mean-over-sequences metrics only: the pooled
  // lve_codetalker is not a mean of the per-sequence values).
  std::map<std::string, std::map<std::string, std::pair<double, double>>> ci;
  if (opt.bootstrap > 0)
    for (const auto& m : methods)
      for (size_t c = 0; c < metrics.size(); ++c) {
        if (metrics::metric_info(metrics[c]).aggregation != metrics::Aggregation::kMeanOverSequences) continue;
        std::vector<double> v;
        for (const auto& s : m.seqs)
          if (s.values.count(metrics[c])) v.push_back(s.values.at(metrics[c]));
        if (v.size() >= 2) ci[m.name][metrics[c]] = bootstrap_ci95(v, opt.bootstrap, opt.seed + c);
      }

  std::vector<const std::map<std::string, double>*> rows;
  for (const auto& m : methods) rows.push_back(&m.summary);
  const auto best = best_rows(rows, metrics);
  auto is_best = [&](const std::string& metric, size_t r) {
    auto it = best.find(metric);
    return it != best.end() && it->second == r;
  };

  ReportFiles f;
  // ---------------- metrics.json ----------------
  f.metrics = nlohmann::json::object();
  for (const auto& m : methods)
    for (const auto& name : metrics) {
      if (!m.summary.count(name)) continue;
      const auto& mm = (*m.j)["metrics"][name];
      const auto& info = metrics::metric_info(name);
      f.metrics[m.name][name] = {{"value", m.summary.at(name)},
                                 {"unit", mm.value("unit", info.unit)},
                                 {"dialect", mm.value("dialect", info.dialect)},
                                 {"aggregation", mm.value("aggregation", std::string(metrics::to_string(info.aggregation)))},
                                 {"better", mm.value("better", std::string(metrics::to_string(info.better)))}};
    }

  // ---------------- Markdown ----------------
  std::ostringstream md;
  md << "# " << opt.title << "\n\n";
  md << "Methods: ";
  for (size_t i = 0; i < methods.size(); ++i) md << (i ? ", " : "") << "`" << methods[i].name << "`";
  md << ". ↓ lower is better, →0 closer to zero is better; best value per column in bold.\n\n";
  if (!opt.layout.empty()) {
    const AblationTable t = ablation_table(results, opt.layout);
    md << "## " << ablation_caption(t) << "\n\n" << ablation_markdown(t) << '\n';
    f.ablation_csv = ablation_csv(t);
    f.ablation_latex = ablation_latex(t);
  }
  md << "## Summary\n\n";
  std::vector<MethodSummary> ms;
  for (const auto& m : methods) ms.emplace_back(m.name, m.summary);
  md << summary_markdown(ms, metrics);
  if (!opt.published.empty()) {
    for (const auto& t : opt.published) {
      md << "\n### Published reference: " << t.title << " — published, not re-measured\n\n";
      if (!t.source.empty()) md << "Source: " << t.source << ". ";
      if (!t.note.empty()) md << t.note;
      md << "\n\n| method |";
      for (const auto& n : metrics) md << ' ' << metric_header(n) << " |";
      md << "\n|---|";
      for (size_t i = 0; i < metrics.size(); ++i) md << "---:|";
      md << '\n';
      for (const auto& [name, vals] : t.rows) {
        md << "| " << md_escape(name) << " (published, not re-measured) |";
        for (const auto& n : metrics) md << ' ' << (vals.count(n) ? format_value(vals.at(n)) : "–") << " |";
        md << '\n';
      }
    }
  }
  if (!ci.empty()) {
    md << "\n95 % bootstrap confidence intervals over sequences (" << opt.bootstrap << " resamples, seed " << opt.seed
       << "):\n\n| method |";
    for (const auto& n : metrics) md << ' ' << metric_header(n) << " |";
    md << "\n|---|";
    for (size_t i = 0; i < metrics.size(); ++i) md << "---:|";
    md << '\n';
    for (const auto& m : methods) {
      md << "| " << md_escape(m.name) << " |";
      for (const auto& n : metrics) {
        auto it = ci[m.name].find(n);
        if (it == ci[m.name].end()) md << " – |";
        else md << " [" << format_value(it->second.first) << ", " << format_value(it->second.second) << "] |";
      }
      md << '\n';
    }
  }

  // per subject: mean of the per-sequence values of that subject's sequences
  struct SubjectRow {
    std::string method, subject;
    size_t n = 0;
    std::map<std::string, double> mean;
  };
  std::vector<SubjectRow> subj_rows;
  for (const auto& m : methods) {
    std::map<std::string, std::vector<const Method::Seq*>> by;
    for (const auto& s : m.seqs) by[s.subject].push_back(&s);
    for (const auto& [subj, list] : by) {
      SubjectRow r{m.name, subj, list.size(), {}};
      for (const auto& n : metrics) {
        double sum = 0;
        size_t k = 0;
        for (const auto* s : list)
          if (s->values.count(n)) sum += s->values.at(n), ++k;
        if (k) r.mean[n] = sum / static_cast<double>(k);
      }
      subj_rows.push_back(std::move(r));
    }
  }
  md << "\n## Per subject\n\nMean of the per-sequence values over each subject's sequences "
        "(for the pooled `lve_codetalker` this is a mean of per-sequence values, not the pooled value).\n\n";
  md << "| method | subject | sequences |";
  for (const auto& n : metrics) md << ' ' << metric_header(n) << " |";
  md << "\n|---|---|---:|";
  for (size_t i = 0; i < metrics.size(); ++i) md << "---:|";
  md << '\n';
  for (const auto& r : subj_rows) {
    md << "| " << md_escape(r.method) << " | " << md_escape(r.subject) << " | " << r.n << " |";
    for (const auto& n : metrics) md << ' ' << (r.mean.count(n) ? format_value(r.mean.at(n)) : "–") << " |";
    md << '\n';
  }

  md << "\n## Per sequence\n\n";
  for (const auto& m : methods) {
    md << "<details><summary>" << html_escape(m.name) << ": " << m.seqs.size() << " sequences</summary>\n\n";
    md << "| sequence | subject | frames | frames dropped |";
    for (const auto& n : metrics) md << ' ' << metric_header(n) << " |";
    md << "\n|---|---|---:|---:|";
    for (size_t i = 0; i < metrics.size(); ++i) md << "---:|";
    md << '\n';
    for (const auto& s : m.seqs) {
      md << "| " << md_escape(s.id) << " | " << md_escape(s.subject) << " | " << s.frames << " | " << s.dropped << " |";
      for (const auto& n : metrics) md << ' ' << (s.values.count(n) ? format_value(s.values.at(n)) : "–") << " |";
      md << '\n';
    }
    md << "\n</details>\n\n";
  }

  md << "## Provenance\n\n";
  std::vector<std::vector<std::pair<std::string, std::string>>> provs;
  for (const auto& m : methods) provs.push_back(provenance_of(m, metrics));
  for (size_t i = 0; i < methods.size(); ++i) {
    md << "### " << methods[i].name << "\n\n";
    for (const auto& [k, v] : provs[i]) md << "- **" << k << "**: " << v << '\n';
    md << '\n';
  }
  if (!opt.images.empty()) {
    md << "## Figures\n\n";
    for (const auto& im : opt.images) {
      std::string file = im.path.substr(im.path.find_last_of('/') == std::string::npos ? 0 : im.path.find_last_of('/') + 1);
      md << "![" << im.caption << "](" << file << ")\n\n" << im.caption << "\n\n";
    }
  }
  f.markdown = md.str();

  // ---------------- HTML ----------------
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << html_escape(opt.title)
    << "</title>\n<style>" << kCss << "</style></head><body>\n";
  h << "<h1>" << html_escape(opt.title) << "</h1>\n<p class=\"note\">↓ lower is better, →0 closer to zero is better; "
       "best value per column in bold. Hover a header for the metric's definition.</p>\n";
  if (!opt.layout.empty()) {
    const AblationTable t = ablation_table(results, opt.layout);
    h << "<h2>" << html_escape(ablation_caption(t)) << "</h2>\n" << ablation_html(t);
  }
  auto header_row = [&](std::ostream& o, const std::vector<std::string>& lead) {
    o << "<tr>";
    for (const auto& l : lead) o << "<th>" << html_escape(l) << "</th>";
    for (const auto& n : metrics)
      o << "<th title=\"" << html_escape(metrics::metric_info(n).dialect + ": " + metrics::metric_info(n).description)
        << "\">" << html_escape(metric_header(n)) << "</th>";
    o << "</tr>\n";
  };
  h << "<h2>Summary</h2>\n<table>\n";
  header_row(h, {"method"});
  for (size_t r = 0; r < methods.size(); ++r) {
    h << "<tr><td>" << html_escape(methods[r].name) << "</td>";
    for (const auto& n : metrics) {
      auto it = methods[r].summary.find(n);
      h << "<td class=\"num" << (is_best(n, r) ? " best" : "") << "\">"
        << (it == methods[r].summary.end() ? "–" : html_escape(format_value(it->second)));
      auto ci_it = ci.find(methods[r].name);
      if (ci_it != ci.end() && ci_it->second.count(n))
        h << "<br><span class=\"ci\">[" << format_value(ci_it->second.at(n).first) << ", "
          << format_value(ci_it->second.at(n).second) << "]</span>";
      h << "</td>";
    }
    h << "</tr>\n";
  }
  for (const auto& t : opt.published)
    for (const auto& [name, vals] : t.rows) {
      // the table's title is in the note under the table (and on hover): a long one here made
      // the rows many lines tall
      h << "<tr class=\"published\"><td title=\"" << html_escape(t.title) << "\">" << html_escape(name)
        << " <small>(published, not re-measured)</small></td>";
      for (const auto& n : metrics)
        h << "<td class=\"num\">" << (vals.count(n) ? html_escape(format_value(vals.at(n))) : "–") << "</td>";
      h << "</tr>\n";
    }
  h << "</table>\n";
  if (!ci.empty())
    h << "<p class=\"note\">Brackets: 95 % percentile-bootstrap confidence interval of the mean over sequences ("
      << opt.bootstrap << " resamples, seed " << opt.seed << ").</p>\n";
  for (const auto& t : opt.published)
    h << "<p class=\"note\">Published rows: " << html_escape(t.title) << (t.source.empty() ? "" : ", " + html_escape(t.source))
      << ". " << html_escape(t.note) << "</p>\n";

  h << "<h2>Per subject</h2>\n<p class=\"note\">Mean of the per-sequence values over each subject's sequences.</p>\n<table>\n";
  header_row(h, {"method", "subject", "sequences"});
  for (const auto& r : subj_rows) {
    h << "<tr><td>" << html_escape(r.method) << "</td><td>" << html_escape(r.subject) << "</td><td class=\"num\">" << r.n
      << "</td>";
    for (const auto& n : metrics)
      h << "<td class=\"num\">" << (r.mean.count(n) ? html_escape(format_value(r.mean.at(n))) : "–") << "</td>";
    h << "</tr>\n";
  }
  h << "</table>\n";

  if (!opt.images.empty()) {
    h << "<h2>Figures</h2>\n";
    for (const auto& im : opt.images) {
      std::string bytes = read_binary(im.path);
      if (bytes.size() < 8 || bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0)
        throw InputError(im.path, "not a PNG image");
      h << "<figure><img alt=\"" << html_escape(im.caption) << "\" src=\"data:image/png;base64," << base64(bytes)
        << "\"><figcaption>" << html_escape(im.caption) << "</figcaption></figure>\n";
    }
  }

  h << "<h2>Per sequence</h2>\n";
  for (const auto& m : methods) {
    h << "<details><summary>" << html_escape(m.name) << ": " << m.seqs.size() << " sequences</summary>\n<table>\n";
    header_row(h, {"sequence", "subject", "frames", "frames dropped"});
    for (const auto& s : m.seqs) {
      h << "<tr><td>" << html_escape(s.id) << "</td><td>" << html_escape(s.subject) << "</td><td class=\"num\">" << s.frames
        << "</td><td class=\"num\">" << s.dropped << "</td>";
      for (const auto& n : metrics)
        h << "<td class=\"num\">" << (s.values.count(n) ? html_escape(format_value(s.values.at(n))) : "–") << "</td>";
      h << "</tr>\n";
    }
    h << "</table></details>\n";
  }
  h << "<h2>Provenance</h2>\n";
  for (size_t i = 0; i < methods.size(); ++i) {
    h << "<h3>" << html_escape(methods[i].name) << "</h3>\n<dl class=\"prov\">\n";
    for (const auto& [k, v] : provs[i]) h << "<dt>" << html_escape(k) << "</dt><dd>" << html_escape(v) << "</dd>\n";
    h << "</dl>\n";
  }
  h << "</body></html>\n";
  // Every table in a horizontally scrolling box: a wide table (many metrics) never runs off the
  // page or gets cut off; it scrolls inside the page instead.
  std::string html = h.str();
  for (size_t p = 0; (p = html.find("<table", p)) != std::string::npos; p += 22) html.insert(p, "<div class=\"wide\">");
  for (size_t p = 0; (p = html.find("</table>", p)) != std::string::npos; p += 14) html.insert(p + 8, "</div>");
  f.html = std::move(html);

  // ---------------- LaTeX ----------------
  if (opt.latex) {
    std::ostringstream t;
    t << "% lipbench report: summary table (needs \\usepackage{booktabs})\n";
    t << "\\begin{tabular}{l" << std::string(metrics.size(), 'r') << "}\n\\toprule\nMethod";
    for (const auto& n : metrics) {
      const auto& info = metrics::metric_info(n);
      std::string arrow = info.better == metrics::Better::kCloserToZero ? "$\\rightarrow 0$" : "$\\downarrow$";
      std::string unit = info.unit == "m^2" ? "m$^2$" : tex_escape(info.unit);
      t << " & " << tex_escape(n) << " (" << unit << ") " << arrow;
    }
    t << " \\\\\n\\midrule\n";
    for (size_t r = 0; r < methods.size(); ++r) {
      t << tex_escape(methods[r].name);
      for (const auto& n : metrics) {
        auto it = methods[r].summary.find(n);
        std::string v = it == methods[r].summary.end() ? "--" : tex_escape(format_value(it->second));
        t << " & " << (is_best(n, r) ? "\\textbf{" + v + "}" : v);
      }
      t << " \\\\\n";
    }
    if (!opt.published.empty()) {
      t << "\\midrule\n";
      for (const auto& pt : opt.published)
        for (const auto& [name, vals] : pt.rows) {
          t << "\\textit{" << tex_escape(name) << "} (published)";
          for (const auto& n : metrics) t << " & " << (vals.count(n) ? "\\textit{" + tex_escape(format_value(vals.at(n))) + "}" : "--");
          t << " \\\\\n";
        }
    }
    t << "\\bottomrule\n\\end{tabular}\n";
    f.latex = t.str();
  }
  return f;
}

}  // namespace lipbench::reports
