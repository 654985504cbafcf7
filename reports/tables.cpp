#include "reports/tables.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "metrics/sequence_scorer.hpp"
#include "reports/escape.hpp"

namespace lipbench::reports {

std::string metric_header(const std::string& metric) {
  const auto& info = metrics::metric_info(metric);
  std::string arrow = info.better == metrics::Better::kLower ? " ↓" : " →0";
  return metric + " (" + info.unit + ")" + arrow;
}

std::string format_value(double v) {
  if (!std::isfinite(v)) return "nan";
  char buf[64];
  double a = std::fabs(v);
  if (a != 0.0 && (a < 1e-3 || a >= 1e6)) std::snprintf(buf, sizeof buf, "%.5e", v);
  else std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

static bool better(const std::string& metric, double a, double b) {
  const auto& info = metrics::metric_info(metric);
  if (info.better == metrics::Better::kCloserToZero) return std::fabs(a) < std::fabs(b);
  return a < b;
}

std::string summary_markdown(const std::vector<MethodSummary>& methods, const std::vector<std::string>& metrics) {
  std::ostringstream s;
  s << "| method |";
  for (const auto& m : metrics) s << ' ' << metric_header(m) << " |";
  s << "\n|---|";
  for (size_t i = 0; i < metrics.size(); ++i) s << "---:|";
  s << '\n';
  std::vector<size_t> best(metrics.size(), std::numeric_limits<size_t>::max());
  if (methods.size() > 1) {
    for (size_t c = 0; c < metrics.size(); ++c)
      for (size_t r = 0; r < methods.size(); ++r) {
        auto it = methods[r].second.find(metrics[c]);
        if (it == methods[r].second.end() || !std::isfinite(it->second)) continue;
        if (best[c] == std::numeric_limits<size_t>::max() ||
            better(metrics[c], it->second, methods[best[c]].second.at(metrics[c])))
          best[c] = r;
      }
  }
  for (size_t r = 0; r < methods.size(); ++r) {
    s << "| " << methods[r].first << " |";
    for (size_t c = 0; c < metrics.size(); ++c) {
      auto it = methods[r].second.find(metrics[c]);
      std::string v = it == methods[r].second.end() ? "–" : format_value(it->second);
      if (best[c] == r) v = "**" + v + "**";
      s << ' ' << v << " |";
    }
    s << '\n';
  }
  return s.str();
}

std::string summary_text(const metrics::EvalOutcome& out) {
  std::ostringstream s;
  char line[256];
  std::snprintf(line, sizeof line, "%-16s %14s  %-9s %-13s %s\n", "metric", "value", "unit", "dialect", "aggregation");
  s << line;
  for (const auto& m : out.metrics) {
    const auto& info = metrics::metric_info(m);
    auto it = out.summary.find(m);
    std::snprintf(line, sizeof line, "%-16s %14s  %-9s %-13s %s\n", m.c_str(),
                  it == out.summary.end() ? "–" : format_value(it->second).c_str(), info.unit.c_str(),
                  info.dialect.c_str(), metrics::to_string(info.aggregation));
    s << line;
  }
  return s.str();
}

std::vector<BreakdownRow> breakdown_rows(const nlohmann::json& breakdown) {
  std::vector<BreakdownRow> rows;
  for (const char* kind : {"emotion", "intensity"}) {
    if (!breakdown.contains(kind) || !breakdown[kind].is_object()) continue;
    std::vector<std::pair<int64_t, BreakdownRow>> groups;
    for (const auto& [name, g] : breakdown[kind].items()) {
      BreakdownRow r;
      r.kind = kind;
      r.group = name;
      r.sequences = g.value("sequences", int64_t{0});
      if (g.contains("metrics") && g["metrics"].is_object())
        for (const auto& [m, v] : g["metrics"].items())
          if (v.is_number()) r.values[m] = v.get<double>();
      groups.emplace_back(g.value("code", int64_t{0}), std::move(r));
    }
    std::stable_sort(groups.begin(), groups.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (auto& [code, r] : groups) rows.push_back(std::move(r));
  }
  return rows;
}

std::string breakdown_text(const nlohmann::json& breakdown, const std::vector<std::string>& metrics) {
  const std::vector<BreakdownRow> rows = breakdown_rows(breakdown);
  std::vector<std::string> cols;
  for (const auto& m : metrics)
    if (std::any_of(rows.begin(), rows.end(), [&](const BreakdownRow& r) { return r.values.count(m) > 0; })) cols.push_back(m);
  std::ostringstream s;
  char cell[64];
  std::snprintf(cell, sizeof cell, "%-10s %-10s %5s", "by", "group", "seqs");
  s << cell;
  for (const auto& m : cols) {
    std::snprintf(cell, sizeof cell, " %14s", m.c_str());
    s << cell;
  }
  s << '\n';
  for (const auto& r : rows) {
    std::snprintf(cell, sizeof cell, "%-10s %-10s %5lld", r.kind.c_str(), r.group.c_str(), static_cast<long long>(r.sequences));
    s << cell;
    for (const auto& m : cols) {
      auto it = r.values.find(m);
      std::snprintf(cell, sizeof cell, " %14s", it == r.values.end() ? "–" : format_value(it->second).c_str());
      s << cell;
    }
    s << '\n';
  }
  return s.str();
}

static std::string csv_number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string sequences_csv(const metrics::EvalOutcome& out) {
  std::ostringstream s;
  // A "sample" column only when samples were scored (the CSV of other predictions is unchanged).
  const bool samples = std::any_of(out.sequences.begin(), out.sequences.end(), [](const auto& q) { return q.sample >= 0; });
  s << (samples ? "id,subject,sample,frames,frames_dropped" : "id,subject,frames,frames_dropped");
  for (const auto& m : out.metrics) s << ',' << m;
  s << '\n';
  for (const auto& q : out.sequences) {
    s << csv_field(q.id) << ',' << csv_field(q.subject) << ',';
    if (samples) s << (q.sample >= 0 ? std::to_string(q.sample) : "") << ',';
    s << q.frames << ',' << q.frames_dropped;
    for (const auto& m : out.metrics) {
      auto it = q.score.values.find(m);
      s << ',' << (it == q.score.values.end() ? "" : csv_number(it->second));
    }
    s << '\n';
  }
  int64_t frames = 0, dropped = 0;
  for (const auto& q : out.sequences) {
    frames += q.frames;
    dropped += q.frames_dropped;
  }
  s << (samples ? "summary,,," : "summary,,") << frames << ',' << dropped;
  for (const auto& m : out.metrics) {
    auto it = out.summary.find(m);
    s << ',' << (it == out.summary.end() ? "" : csv_number(it->second));
  }
  s << '\n';
  return s.str();
}

SequenceSetMarks sequence_set_marks(const std::vector<std::string>& names, const std::vector<std::set<std::string>>& sets) {
  SequenceSetMarks m;
  m.different.assign(sets.size(), false);
  size_t largest = 0;
  for (size_t i = 1; i < sets.size(); ++i)
    if (sets[i].size() > sets[largest].size()) largest = i;
  std::string list;
  for (size_t i = 0; i < sets.size(); ++i) {
    if (sets[i] == sets[largest]) continue;
    m.different[i] = true;
    list += (list.empty() ? "" : ", ") + names[i] + " " + std::to_string(sets[i].size());
  }
  if (!list.empty())
    m.note = "† scored on a different set of sequences than " + names[largest] + " (" +
             std::to_string(sets[largest].size()) + " sequences): " + list + " — their means are not comparable.";
  return m;
}

}  // namespace lipbench::reports
