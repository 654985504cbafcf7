#include "reports/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "metrics/sequence_scorer.hpp"
#include "reports/compare.hpp"
#include "reports/report_model.hpp"
#include "reports/stats.hpp"
#include "reports/tables.hpp"

namespace lipbench::reports {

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
    t.dataset = j.value("dataset", "");
    t.split = j.value("split", "");
    if (t.split.empty() != t.dataset.empty()) throw FormatError(path, "\"dataset\" and \"split\" go together");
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
    throw FormatError(path, e.located_reason());
  }
  return t;
}

AblationTable ablation_table(const std::vector<ReportInput>& results, const std::string& layout) {
  std::vector<AblationSource> sources;
  for (const auto& r : results) sources.push_back({r.path, &r.result});
  return build_ablation_table(sources, layout);
}

namespace {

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
std::vector<std::pair<std::string, std::string>> provenance_of(const ReportMethod& m, const std::vector<std::string>& metrics) {
  std::vector<std::pair<std::string, std::string>> p;
  const auto& j = *m.result;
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
  if (!m.first_token.empty())
    p.emplace_back("model", m.model + " (first_token " + m.first_token + ", sha256 " + m.model_sha256 + ")");
  int64_t frames = 0, dropped = 0, max_dropped = 0;
  for (const auto& s : m.sequences) {
    frames += s.frames;
    dropped += s.dropped;
    max_dropped = std::max(max_dropped, s.dropped);
  }
  p.emplace_back("sequences / frames scored", std::to_string(m.sequences.size()) + " / " + std::to_string(frames));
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

/// The model lines of the summary (ReportModel::model_note, first_token_note).
void model_notes(ReportModel& model) {
  std::map<std::string, std::vector<std::string>> by_token;  // first_token → methods
  std::string line;
  for (const auto& m : model.methods) {
    if (m.first_token.empty()) continue;
    // "n/a": a FaceFormer or CodeTalker model, which has no first token: not a version mix
    if (m.first_token != "n/a") by_token[m.first_token].push_back(m.name);
    line += (line.empty() ? "" : "; ") + ("`" + m.name + "` first_token " + m.first_token + ", sha256 " +
                                          m.model_sha256.substr(0, 12));
  }
  if (line.empty()) return;
  std::vector<std::string> unknown;
  for (const auto& m : model.methods)
    if (m.first_token.empty()) unknown.push_back("`" + m.name + "`");
  model.model_note = "Models (from the predictions' run.json): " + line;
  if (!unknown.empty()) {
    model.model_note += "; not recorded for ";
    for (size_t i = 0; i < unknown.size(); ++i) model.model_note += (i ? ", " : "") + unknown[i];
  }
  model.model_note += ".";
  if (by_token.size() < 2) return;
  std::string groups;
  for (const auto& [token, names] : by_token) {
    groups += (groups.empty() ? "" : "; ") + token + ": ";
    for (size_t i = 0; i < names.size(); ++i) groups += (i ? ", " : "") + ("`" + names[i] + "`");
  }
  model.first_token_note = "Warning: these methods come from models with different first_token (" + groups +
                           "): the two versions of the official Imitator code predict differently from the same "
                           "checkpoint (docs/MODEL.md \"The official code\"), so the rows differ in code version, "
                           "not only in model.";
}

std::string read_binary(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot read the image");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Reads the results into the model (validating them), computes the best rows, CIs, per-subject
/// means and provenance, builds the ablation table and reads the figures.
ReportModel report_model(const std::vector<ReportInput>& results, const ReportOptions& opt) {
  if (results.empty()) throw OptionError("results", "no result files");
  ReportModel model;
  model.title = opt.title;
  auto& methods = model.methods;
  std::set<std::string> names_used;
  for (const auto& r : results) {
    ReportMethod m;
    m.path = r.path;
    m.result = &r.result;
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
        ReportSequence q;
        q.id = s.value("id", "");
        q.subject = s.value("subject", "");
        q.frames = s.value("frames", int64_t{0});
        q.dropped = s.value("frames_dropped", int64_t{0});
        if (s.contains("metrics") && s["metrics"].is_object())
          for (auto& [k, v] : s["metrics"].items())
            if (v.is_number()) q.values[k] = v.get<double>();
        m.sequences.push_back(std::move(q));
      }
    if (r.result.contains("prediction_provenance") && r.result["prediction_provenance"].is_object()) {
      const auto& pp = r.result["prediction_provenance"];
      m.first_token = json_scalar(pp, "first_token");
      m.model_sha256 = json_scalar(pp, "model_sha256");
      m.model = json_scalar(pp, "model");
    }
    methods.push_back(std::move(m));
  }
  // Methods scored on different sets of sequences are marked: a mean over 10 sequences does not
  // rank against a mean over 12.
  {
    std::vector<std::string> names;
    std::vector<std::set<std::string>> sets;
    for (const auto& m : methods) {
      names.push_back(m.name);
      std::set<std::string> ids;
      for (const auto& q : m.sequences) ids.insert(q.id);
      sets.push_back(std::move(ids));
    }
    SequenceSetMarks marks = sequence_set_marks(names, sets);
    model.different_set = std::move(marks.different);
    model.coverage_note = std::move(marks.note);
  }
  // Metric columns: report order of metric_table(), only those some result has.
  auto& metrics = model.metrics;
  for (const auto& info : metrics::metric_table())
    if (std::any_of(methods.begin(), methods.end(), [&](const ReportMethod& m) { return m.summary.count(info.name) > 0; }))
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
  auto& ci = model.ci;
  model.bootstrap = opt.bootstrap;
  model.seed = opt.seed;
  if (opt.bootstrap > 0)
    for (const auto& m : methods)
      for (size_t c = 0; c < metrics.size(); ++c) {
        if (metrics::metric_info(metrics[c]).aggregation != metrics::Aggregation::kMeanOverSequences) continue;
        std::vector<double> v;
        for (const auto& s : m.sequences)
          if (s.values.count(metrics[c])) v.push_back(s.values.at(metrics[c]));
        if (v.size() >= 2) ci[m.name][metrics[c]] = bootstrap_ci95(v, opt.bootstrap, opt.seed + c);
      }

  std::vector<const std::map<std::string, double>*> rows;
  for (const auto& m : methods) rows.push_back(&m.summary);
  model.best = best_rows(rows, metrics);

  // per subject: mean of the per-sequence values of that subject's sequences
  for (const auto& m : methods) {
    std::map<std::string, std::vector<const ReportSequence*>> by;
    for (const auto& s : m.sequences) by[s.subject].push_back(&s);
    for (const auto& [subj, list] : by) {
      SubjectRow r{m.name, subj, list.size(), {}};
      for (const auto& n : metrics) {
        double sum = 0;
        size_t k = 0;
        for (const auto* s : list)
          if (s->values.count(n)) sum += s->values.at(n), ++k;
        if (k) r.mean[n] = sum / static_cast<double>(k);
      }
      model.subjects.push_back(std::move(r));
    }
  }
  for (const auto& m : methods)  // 3D MEAD: the result's own per-emotion / per-intensity aggregates
    if (m.result && m.result->contains("breakdown"))
      for (auto& r : breakdown_rows((*m.result)["breakdown"])) model.breakdown.emplace_back(m.name, std::move(r));
  for (auto& m : methods) m.provenance = provenance_of(m, metrics);
  model_notes(model);
  model.published = opt.published;
  model.viewer_html = opt.viewer_html;
  if (!opt.layout.empty()) model.ablation = ablation_table(results, opt.layout);
  for (const auto& im : opt.images) {
    ReportFigure f;
    f.caption = im.caption;
    f.file_name = im.path.substr(im.path.find_last_of('/') == std::string::npos ? 0 : im.path.find_last_of('/') + 1);
    f.png = read_binary(im.path);
    if (f.png.size() < 8 || f.png.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) throw InputError(im.path, "not a PNG image");
    model.figures.push_back(std::move(f));
  }
  return model;
}

}  // namespace

ReportFiles build_report(const std::vector<ReportInput>& results, const ReportOptions& opt) {
  const ReportModel model = report_model(results, opt);
  ReportFiles f;
  f.metrics = nlohmann::json::object();
  for (const auto& m : model.methods)
    for (const auto& name : model.metrics) {
      if (!m.summary.count(name)) continue;
      const auto& mm = (*m.result)["metrics"][name];
      const auto& info = metrics::metric_info(name);
      f.metrics[m.name][name] = {{"value", m.summary.at(name)},
                                 {"unit", mm.value("unit", info.unit)},
                                 {"dialect", mm.value("dialect", info.dialect)},
                                 {"aggregation", mm.value("aggregation", std::string(metrics::to_string(info.aggregation)))},
                                 {"better", mm.value("better", std::string(metrics::to_string(info.better)))}};
    }

  // The command prints "warning: ..." itself.
  const std::string prefix = "Warning: ";
  if (!model.first_token_note.empty()) f.warnings.push_back(model.first_token_note.substr(prefix.size()));
  f.markdown = render_markdown(model);
  f.html = render_html(model);
  if (opt.latex) f.latex = render_latex(model);
  if (model.ablation) {
    f.ablation_csv = ablation_csv(*model.ablation);
    f.ablation_latex = ablation_latex(*model.ablation);
  }
  return f;
}

}  // namespace lipbench::reports
