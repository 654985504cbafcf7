#include "reports/compare.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "metrics/sequence_scorer.hpp"
#include "reports/tables.hpp"

namespace lipbench::reports {

Tolerance parse_tolerance(const std::string& s) {
  std::string t = s;
  while (!t.empty() && std::isspace(static_cast<unsigned char>(t.back()))) t.pop_back();
  while (!t.empty() && std::isspace(static_cast<unsigned char>(t.front()))) t.erase(t.begin());
  Tolerance tol;
  tol.relative = !t.empty() && t.back() == '%';
  if (tol.relative) {
    t.pop_back();
    while (!t.empty() && std::isspace(static_cast<unsigned char>(t.back()))) t.pop_back();
  }
  size_t used = 0;
  double v = 0;
  bool ok = !t.empty();
  if (ok) {
    try {
      v = std::stod(t, &used);
    } catch (const std::exception&) {
      ok = false;
    }
  }
  if (!ok || used != t.size() || !std::isfinite(v) || v < 0)
    throw OptionError("tolerance", "expected a non-negative percentage like '2%' or an absolute value like '0.01', got '" +
                                        s + "'");
  tol.value = tol.relative ? v / 100.0 : v;
  return tol;
}

const Tolerance& ToleranceSpec::of(const std::string& metric) const {
  auto it = per_metric.find(metric);
  return it != per_metric.end() ? it->second : fallback;
}

ToleranceSpec parse_tolerance_spec(const std::string& s) {
  ToleranceSpec spec;
  bool have_default = false;
  size_t start = 0;
  for (;;) {
    const size_t comma = s.find(',', start);
    const std::string item = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const size_t eq = item.find('=');
    if (eq == std::string::npos) {
      if (have_default)
        throw OptionError("tolerance", "two default tolerances in '" + s + "' (give one, plus METRIC=VALUE items)");
      spec.fallback = parse_tolerance(item);
      have_default = true;
    } else {
      std::string name = item.substr(0, eq);
      while (!name.empty() && std::isspace(static_cast<unsigned char>(name.back()))) name.pop_back();
      while (!name.empty() && std::isspace(static_cast<unsigned char>(name.front()))) name.erase(name.begin());
      try {
        metrics::metric_info(name);
      } catch (const InputError&) {
        throw OptionError("tolerance", "unknown metric '" + name + "' (valid: " + metrics::metric_names_text() + ")");
      }
      if (spec.per_metric.count(name)) throw OptionError("tolerance", "metric '" + name + "' is given twice");
      spec.per_metric[name] = parse_tolerance(item.substr(eq + 1));
    }
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return spec;
}

std::string tolerance_string(const Tolerance& t) {
  char buf[64];
  if (t.relative) std::snprintf(buf, sizeof buf, "%g%%", t.value * 100);
  else std::snprintf(buf, sizeof buf, "%g", t.value);
  return buf;
}

std::string method_name(const nlohmann::json& result) {
  std::string p;
  if (result.contains("pred") && result["pred"].is_object() && result["pred"].contains("path") &&
      result["pred"]["path"].is_string())
    p = result["pred"]["path"].get<std::string>();
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  std::string name = std::filesystem::path(p).filename().string();
  return name.empty() ? "method" : name;
}

namespace {

struct MetricMeta {
  std::string better = "lower";
  std::string unit;
};

MetricMeta meta_of(const std::string& name, const nlohmann::json* m) {
  MetricMeta out;
  try {
    const auto& info = metrics::metric_info(name);
    out.better = metrics::to_string(info.better);
    out.unit = info.unit;
  } catch (const Error&) {
    // a metric this version does not know: rely on the JSON
  }
  if (m && m->is_object()) {
    if (m->contains("better") && (*m)["better"].is_string()) out.better = (*m)["better"].get<std::string>();
    if (m->contains("unit") && (*m)["unit"].is_string()) out.unit = (*m)["unit"].get<std::string>();
  }
  return out;
}

double summary_value(const nlohmann::json& j, const std::string& metric, const std::string& path) {
  const auto& m = j["metrics"][metric];
  if (!m.is_object() || !m.contains("value") || !m["value"].is_number())
    throw FormatError(path, "metric '" + metric + "' has no numeric \"value\"");
  return m["value"].get<double>();
}

void check_result(const nlohmann::json& j, const std::string& path) {
  if (!j.is_object() || !j.contains("metrics") || !j["metrics"].is_object())
    throw FormatError(path, "not a lipbench result JSON (no \"metrics\" object)");
  if (j.contains("sequences") && !j["sequences"].is_array())
    throw FormatError(path, "\"sequences\" is not an array");
}

/// id → metric → value of the "sequences" array.
std::map<std::string, std::map<std::string, double>> sequence_values(const nlohmann::json& j, const std::string& path) {
  std::map<std::string, std::map<std::string, double>> out;
  if (!j.contains("sequences")) return out;
  for (const auto& s : j["sequences"]) {
    if (!s.is_object() || !s.contains("id") || !s["id"].is_string())
      throw FormatError(path, "a sequence entry has no string \"id\"");
    auto& row = out[s["id"].get<std::string>()];
    if (s.contains("metrics") && s["metrics"].is_object())
      for (auto& [k, v] : s["metrics"].items())
        if (v.is_number()) row[k] = v.get<double>();
  }
  return out;
}

/// Verdict of base → now for a metric whose better direction is `better`.
std::string verdict(double base, double now, const std::string& better, const Tolerance& tol) {
  double worse_by = better == "closer_to_zero" ? std::fabs(now) - std::fabs(base) : now - base;
  double scale = better == "closer_to_zero" ? std::fabs(base) : std::fabs(base);
  double allowed = tol.relative ? tol.value * scale : tol.value;
  if (!std::isfinite(now) && std::isfinite(base)) return "worse";
  if (worse_by > allowed) return "worse";
  if (-worse_by > allowed) return "better";
  return "same";
}

Change make_change(const std::string& metric, const std::string& seq, std::optional<double> b, std::optional<double> n,
                   const MetricMeta& meta, const Tolerance& tol) {
  Change c;
  c.metric = metric;
  c.sequence = seq;
  c.base = b;
  c.now = n;
  c.better = meta.better;
  c.unit = meta.unit;
  c.tolerance = tol;
  if (b && n) {
    c.delta = *n - *b;
    c.relative = *b != 0 ? c.delta / std::fabs(*b) : 0;
    c.verdict = verdict(*b, *n, meta.better, tol);
  } else {
    c.verdict = b ? "missing" : "new";
  }
  return c;
}

/// Fields that differ between runs that are equally comparable (see compare.hpp).
bool ignored_field(const std::string& field, bool metric_block) {
  if (field == "lipbench.command" || field == "data.path" || field == "pred.path" || field == "data.abs_path" ||
      field == "pred.abs_path")
    return true;
  if (field == "protocol.imitator_running_mean") return true;  // values of the run, not provenance
  if (field == "protocol.lip_source.source") return true;      // a file location, as region.source
  // codetalker-biwi's per-condition means and their aggregate: values of the run
  if (field == "protocol.conditions" || field == "protocol.condition_aggregate") return true;
  // --region's files: locations (their contents are compared through the regions' sha256)
  if (field.rfind("protocol.regions.", 0) == 0 && field.size() > 6 && field.compare(field.size() - 6, 6, ".files") == 0)
    return true;
  if (!metric_block) return false;
  const size_t dot = field.find('.');
  const std::string rest = dot == std::string::npos ? field : field.substr(dot + 1);
  // as_printed: the value in a paper's printed scale (pipeline/printed_scale.hpp), derived from
  // "value" and the preset; not a condition of the measurement.
  return rest == "value" || rest == "description" || rest == "region.source" || rest == "as_printed" ||
         rest.rfind("as_printed.", 0) == 0;
}

/// Appends every field of `a` and `b` below `prefix` whose values differ (objects key by key).
void diff_fields(const std::string& prefix, const nlohmann::json* a, const nlohmann::json* b, bool metric_block,
                 std::vector<ProvenanceChange>& out) {
  if (ignored_field(prefix, metric_block)) return;
  if (a && b && a->is_object() && b->is_object()) {
    std::set<std::string> keys;
    for (auto& [k, v] : a->items()) keys.insert(k);
    for (auto& [k, v] : b->items()) keys.insert(k);
    for (const auto& k : keys)
      diff_fields(prefix + "." + k, a->contains(k) ? &(*a)[k] : nullptr, b->contains(k) ? &(*b)[k] : nullptr,
                  metric_block, out);
    return;
  }
  if (a && b && *a == *b) return;
  if (!a && !b) return;
  ProvenanceChange ch;
  ch.field = prefix;
  ch.in_base = a != nullptr;
  ch.in_new = b != nullptr;
  if (a) ch.base = *a;
  if (b) ch.now = *b;
  out.push_back(std::move(ch));
}

const nlohmann::json* member(const nlohmann::json& j, const std::string& k) {
  return j.is_object() && j.contains(k) ? &j[k] : nullptr;
}

/// A provenance value for a message: strings bare, hashes shortened to 8 characters.
std::string short_value(const nlohmann::json& v, bool present) {
  if (!present) return "(absent)";
  if (!v.is_string()) return v.dump();
  std::string s = v.get<std::string>();
  const bool hex = s.size() >= 32 && s.find_first_not_of("0123456789abcdef") == std::string::npos;
  return hex ? s.substr(0, 8) + "…" : s;
}

std::string join(const std::vector<std::string>& v, size_t max_items = 10) {
  std::string s;
  for (size_t i = 0; i < v.size() && i < max_items; ++i) s += (i ? ", " : "") + v[i];
  if (v.size() > max_items) s += ", … (" + std::to_string(v.size() - max_items) + " more)";
  return s;
}

/// The sequence ids of a result's "sequences" (empty when it has none).
std::set<std::string> sequence_ids(const nlohmann::json& j) {
  std::set<std::string> ids;
  if (const nlohmann::json* s = member(j, "sequences"); s && s->is_array())
    for (const auto& q : *s)
      if (q.is_object() && q.contains("id") && q["id"].is_string()) ids.insert(q["id"].get<std::string>());
  return ids;
}

/// The fields by which `base` and `now` are results of different datasets or protocols (compare.hpp).
std::vector<ProvenanceChange> dataset_changes(const nlohmann::json& base, const nlohmann::json& now) {
  std::vector<ProvenanceChange> out;
  auto field = [&](const char* block, const char* key) {
    const nlohmann::json* bb = member(base, block);
    const nlohmann::json* nb = member(now, block);
    const nlohmann::json* a = bb ? member(*bb, key) : nullptr;
    const nlohmann::json* b = nb ? member(*nb, key) : nullptr;
    if ((!a && !b) || (a && b && *a == *b)) return;
    ProvenanceChange ch;
    ch.field = std::string(block) + "." + key;
    ch.in_base = a != nullptr;
    ch.in_new = b != nullptr;
    if (a) ch.base = *a;
    if (b) ch.now = *b;
    out.push_back(std::move(ch));
  };
  field("data", "layout");
  field("data", "split");
  field("data", "fps");
  // The manifest hash covers the scored sequences: compared only when both scored the same ones.
  if (sequence_ids(base) == sequence_ids(now)) field("data", "sha256");
  field("protocol", "name");
  return out;
}

}  // namespace

Comparison compare_results(const nlohmann::json& base, const nlohmann::json& now, const CompareOptions& opt,
                           const std::string& base_path, const std::string& new_path) {
  check_result(base, base_path);
  check_result(now, new_path);
  Comparison c;
  c.base_name = method_name(base);
  c.new_name = method_name(now);
  c.base_path = base_path;
  c.new_path = new_path;
  c.tolerance = opt.tolerance;
  for (const char* block : {"lipbench", "data", "pred", "protocol"})
    diff_fields(block, member(base, block), member(now, block), false, c.provenance_changes);
  c.dataset_changes = dataset_changes(base, now);
  if (!c.dataset_changes.empty()) {
    std::string what;
    for (const auto& ch : c.dataset_changes)
      what += (what.empty() ? "" : ", ") + ch.field + " differs (base " + short_value(ch.base, ch.in_base) + " → new " +
              short_value(ch.now, ch.in_new) + ")";
    if (!opt.allow_dataset_change)
      throw InputError(new_path, "not comparable with " + base_path + ": " + what +
                                     "; pass " + option_ref("allow_dataset_change") + " to compare them anyway");
    c.warnings.push_back("results of different datasets or protocols (--allow-dataset-change): " + what);
  }

  std::vector<std::string> names;
  if (opt.metrics.empty()) {
    for (auto& [k, v] : base["metrics"].items()) names.push_back(k);
    // report order of metric_table() first, unknown metrics after
    std::vector<std::string> ordered;
    std::set<std::string> have(names.begin(), names.end());
    for (const auto& info : metrics::metric_table())
      if (have.count(info.name)) ordered.push_back(info.name), have.erase(info.name);
    for (const auto& n : names)
      if (have.count(n)) ordered.push_back(n);
    names = ordered;
  } else {
    names = opt.metrics;
    for (const auto& n : names)
      if (!base["metrics"].contains(n))
        throw OptionError("metrics", "metric '" + n + "' is not in " + base_path);
  }

  for (const auto& n : names) {
    const nlohmann::json& bm = base["metrics"][n];
    const bool in_new = now["metrics"].contains(n);
    MetricMeta meta = meta_of(n, &bm);
    std::optional<double> b = summary_value(base, n, base_path);
    std::optional<double> v;
    if (in_new) v = summary_value(now, n, new_path);
    Change ch = make_change(n, "", b, v, meta, opt.tolerance.of(n));
    if (ch.verdict == "worse") {
      c.regression = true;
      c.reasons.push_back(n + " got worse: " + format_value(*b) + " → " + format_value(*v) + " " + meta.unit);
    } else if (ch.verdict == "missing") {
      c.regression = true;
      c.reasons.push_back(n + " is missing from " + new_path);
    }
    if (in_new) diff_fields(n, &bm, &now["metrics"][n], true, c.provenance_changes);
    c.summary.push_back(std::move(ch));
  }
  if (opt.metrics.empty())
    for (auto& [k, v] : now["metrics"].items())
      if (!base["metrics"].contains(k))
        c.warnings.push_back(k + " is only in " + new_path + " (not compared)");

  if (!c.provenance_changes.empty()) {
    c.warnings.push_back(provenance_text(c) + " — the values may not be comparable");
    if (opt.strict_provenance) {
      c.regression = true;
      c.reasons.push_back(std::to_string(c.provenance_changes.size()) + " provenance fields differ (--strict-provenance)");
    }
  }
  // One absolute number for metrics in mm and in m² is almost never what was meant: 0.01 is
  // +1 % of a lip error in mm but many times a whole LVE in m² (a +77 % LVE would pass as "same").
  if (!opt.tolerance.fallback.relative) {
    std::set<std::string> units;
    for (const auto& ch : c.summary)
      if (!opt.tolerance.per_metric.count(ch.metric)) units.insert(ch.unit);
    if (units.size() > 1)
      c.warnings.push_back("--tolerance " + tolerance_string(opt.tolerance.fallback) +
                           " is absolute, in each metric's own unit (" + join(std::vector<std::string>(units.begin(), units.end())) +
                           "); use a percentage or METRIC=VALUE items");
  }

  auto bs = sequence_values(base, base_path);
  auto ns = sequence_values(now, new_path);
  for (const auto& [id, row] : bs) {
    auto it = ns.find(id);
    if (it == ns.end()) {
      c.missing_sequences.push_back(id);
      continue;
    }
    for (const auto& n : names) {
      auto bv = row.find(n);
      auto nv = it->second.find(n);
      if (bv == row.end() && nv == it->second.end()) continue;
      std::optional<double> b, v;
      if (bv != row.end()) b = bv->second;
      if (nv != it->second.end()) v = nv->second;
      Change ch = make_change(n, id, b, v, meta_of(n, &base["metrics"][n]), opt.tolerance.of(n));
      if (ch.verdict == "worse") ++c.sequences_worse;
      if (ch.verdict == "better") ++c.sequences_better;
      c.sequences.push_back(std::move(ch));
    }
  }
  for (const auto& [id, row] : ns)
    if (!bs.count(id)) c.new_sequences.push_back(id);
  if (!c.missing_sequences.empty()) {
    c.regression = true;
    c.reasons.push_back(std::to_string(c.missing_sequences.size()) + " sequences of " + base_path + " are missing from " +
                        new_path + ": " + join(c.missing_sequences));
  }
  if (!c.new_sequences.empty())
    c.warnings.push_back(std::to_string(c.new_sequences.size()) + " sequences only in " + new_path +
                         " (the summaries average different sets): " + join(c.new_sequences));
  if (opt.per_sequence && c.sequences_worse > 0) {
    c.regression = true;
    c.reasons.push_back(std::to_string(c.sequences_worse) + " per-sequence values got worse (--per-sequence)");
  }
  return c;
}

namespace {

std::string signed_value(double v) {
  std::string s = format_value(v);
  return v > 0 ? "+" + s : s;
}

std::string tolerance_text(const Tolerance& t) {
  return tolerance_string(t) + (t.relative ? " relative" : " absolute");
}

std::string tolerance_text(const ToleranceSpec& t) {
  std::string s = tolerance_text(t.fallback);
  if (t.per_metric.empty()) return s;
  s += "; ";
  bool first = true;
  for (const auto& [name, tol] : t.per_metric) {
    s += (first ? "" : ", ") + name + " " + tolerance_text(tol);
    first = false;
  }
  return s;
}

nlohmann::json tolerance_json(const Tolerance& t) { return tolerance_string(t); }

nlohmann::json optional_json(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); }

std::string verdict_cell(const std::string& v) {
  if (v == "worse") return "**worse** ✗";
  if (v == "better") return "better ✓";
  return v;
}

}  // namespace

std::string comparison_markdown(const Comparison& c, size_t max_rows) {
  std::ostringstream s;
  s << "## lipbench compare: " << c.base_name << " (base) → " << c.new_name << " (new)\n\n";
  s << (c.regression ? "**REGRESSION**" : "**OK**: no regression") << " (tolerance " << tolerance_text(c.tolerance)
    << ")\n\n";
  for (const auto& r : c.reasons) s << "- " << r << '\n';
  if (!c.reasons.empty()) s << '\n';
  s << "| metric | unit | better | base | new | change | change % | verdict |\n";
  s << "|---|---|---|---:|---:|---:|---:|---|\n";
  for (const auto& ch : c.summary) {
    s << "| " << ch.metric << " | " << ch.unit << " | " << (ch.better == "closer_to_zero" ? "→0" : "↓") << " | "
      << (ch.base ? format_value(*ch.base) : "–") << " | " << (ch.now ? format_value(*ch.now) : "–") << " | ";
    if (ch.base && ch.now) {
      char pct[32];
      std::snprintf(pct, sizeof pct, "%+.2f%%", ch.relative * 100);
      s << signed_value(ch.delta) << " | " << (*ch.base != 0 ? pct : "–");
    } else {
      s << "– | –";
    }
    s << " | " << verdict_cell(ch.verdict) << " |\n";
  }
  s << '\n';
  if (!c.warnings.empty()) {
    s << "Warnings:\n";
    for (const auto& w : c.warnings) s << "- " << w << '\n';
    s << '\n';
  }
  size_t compared = 0;
  for (const auto& ch : c.sequences)
    if (ch.base && ch.now) ++compared;
  s << "Per sequence: " << compared << " values compared, " << c.sequences_worse << " worse, " << c.sequences_better
    << " better" << (c.missing_sequences.empty() ? "" : ", " + std::to_string(c.missing_sequences.size()) + " sequences missing")
    << ".\n";
  if (c.sequences_worse > 0) {
    s << "\n| sequence | metric | base | new | change | verdict |\n|---|---|---:|---:|---:|---|\n";
    size_t rows = 0;
    for (const auto& ch : c.sequences) {
      if (ch.verdict != "worse") continue;
      if (rows++ == max_rows) {
        s << "| … | " << (c.sequences_worse - max_rows) << " more | | | | |\n";
        break;
      }
      s << "| " << ch.sequence << " | " << ch.metric << " | " << format_value(*ch.base) << " | " << format_value(*ch.now)
        << " | " << signed_value(ch.delta) << " | " << verdict_cell(ch.verdict) << " |\n";
    }
  }
  return s.str();
}

std::string provenance_text(const Comparison& c) {
  if (c.provenance_changes.empty()) return "";
  // Group the same change of several metrics (one region file feeds six metrics): the fields
  // are all named, the values once.
  std::vector<std::pair<std::string, std::vector<std::string>>> groups;  // "(base … → new …)" → fields
  for (const auto& ch : c.provenance_changes) {
    const std::string values =
        "(base " + short_value(ch.base, ch.in_base) + " → new " + short_value(ch.now, ch.in_new) + ")";
    auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == values; });
    if (it == groups.end()) groups.push_back({values, {ch.field}});
    else it->second.push_back(ch.field);
  }
  std::string s = "provenance differs: ";
  for (size_t i = 0; i < groups.size(); ++i)
    s += (i ? ", " : "") + join(groups[i].second, 100) + " " + groups[i].first;
  return s;
}

nlohmann::json comparison_json(const Comparison& c) {
  nlohmann::json j;
  j["base"] = c.base_path;
  j["new"] = c.new_path;
  nlohmann::json per = nlohmann::json::object();
  for (const auto& [name, t] : c.tolerance.per_metric) per[name] = tolerance_json(t);
  j["tolerance"] = {{"default", tolerance_json(c.tolerance.fallback)}, {"per_metric", per}};
  nlohmann::json ms = nlohmann::json::array();
  for (const auto& ch : c.summary) {
    const bool both = ch.base && ch.now;
    ms.push_back({{"metric", ch.metric},
                  {"unit", ch.unit},
                  {"better", ch.better},
                  {"base", optional_json(ch.base)},
                  {"new", optional_json(ch.now)},
                  {"delta", both ? nlohmann::json(ch.delta) : nlohmann::json(nullptr)},
                  {"relative", both && *ch.base != 0 ? nlohmann::json(ch.relative) : nlohmann::json(nullptr)},
                  {"tolerance", tolerance_json(ch.tolerance)},
                  {"verdict", ch.verdict}});
  }
  j["metrics"] = ms;
  nlohmann::json pc = nlohmann::json::array();
  for (const auto& ch : c.provenance_changes) pc.push_back({{"field", ch.field}, {"base", ch.base}, {"new", ch.now}});
  j["provenance_changes"] = pc;
  // with --allow-dataset-change: the fields by which the two are results of different datasets
  nlohmann::json dc = nlohmann::json::array();
  for (const auto& ch : c.dataset_changes) dc.push_back({{"field", ch.field}, {"base", ch.base}, {"new", ch.now}});
  j["dataset_changes"] = dc;
  j["regression"] = c.regression;
  j["reasons"] = c.reasons;
  j["warnings"] = c.warnings;
  j["missing_sequences"] = c.missing_sequences;
  j["new_sequences"] = c.new_sequences;
  j["sequences_worse"] = c.sequences_worse;
  j["sequences_better"] = c.sequences_better;
  return j;
}

}  // namespace lipbench::reports
