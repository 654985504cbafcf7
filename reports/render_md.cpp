// report.md from the report model (report_model.hpp).
#include <sstream>

#include "reports/escape.hpp"
#include "reports/report_model.hpp"
#include "reports/tables.hpp"

namespace lipbench::reports {
namespace {

/// "| <lead> | <metric header> |...\n|---|...|---:|...\n": the header of a table with metric columns.
void metric_table_header(std::ostream& md, const char* lead, const char* lead_align, const std::vector<std::string>& metrics) {
  md << lead;
  for (const auto& n : metrics) md << ' ' << metric_header(n) << " |";
  md << '\n' << lead_align;
  for (size_t i = 0; i < metrics.size(); ++i) md << "---:|";
  md << '\n';
}

std::string value_or_dash(const std::map<std::string, double>& values, const std::string& metric) {
  return values.count(metric) ? format_value(values.at(metric)) : "–";
}

}  // namespace

std::string render_markdown(const ReportModel& m) {
  const auto& metrics = m.metrics;
  std::ostringstream md;
  md << "# " << m.title << "\n\n";
  md << "Methods: ";
  for (size_t i = 0; i < m.methods.size(); ++i)
    md << (i ? ", " : "") << "`" << m.methods[i].name << "` (" << m.methods[i].sequences.size() << " sequences)";
  md << ". ↓ lower is better, →0 closer to zero is better; best value per column in bold.\n\n";
  if (m.ablation) md << "## " << ablation_caption(*m.ablation) << "\n\n" << ablation_markdown(*m.ablation) << '\n';
  md << "## Summary\n\n";
  std::vector<MethodSummary> ms;
  for (size_t i = 0; i < m.methods.size(); ++i) ms.emplace_back(m.row_name(i), m.methods[i].summary);
  md << summary_markdown(ms, metrics);
  if (!m.coverage_note.empty()) md << '\n' << m.coverage_note << '\n';
  if (!m.model_note.empty()) md << '\n' << m.model_note << '\n';
  if (!m.first_token_note.empty()) md << "\n**" << m.first_token_note << "**\n";
  for (const auto& t : m.published) {
    md << "\n### Published reference: " << t.title << " — published, not re-measured\n\n";
    if (!t.source.empty()) md << "Source: " << t.source << ". ";
    if (!t.dataset.empty()) md << "Measured on: " << t.dataset << " " << t.split << ". ";
    if (!t.note.empty()) md << t.note;
    md << "\n\n";
    metric_table_header(md, "| method |", "|---|", metrics);
    for (const auto& [name, vals] : t.rows) {
      md << "| " << md_escape(name) << " (published, not re-measured) |";
      for (const auto& n : metrics) md << ' ' << value_or_dash(vals, n) << " |";
      md << '\n';
    }
  }
  if (!m.ci.empty()) {
    md << "\n95 % bootstrap confidence intervals over sequences (" << m.bootstrap << " resamples, seed " << m.seed
       << "):\n\n";
    metric_table_header(md, "| method |", "|---|", metrics);
    for (const auto& x : m.methods) {
      md << "| " << md_escape(x.name) << " |";
      auto ci = m.ci.find(x.name);
      for (const auto& n : metrics) {
        if (ci == m.ci.end() || !ci->second.count(n)) md << " – |";
        else md << " [" << format_value(ci->second.at(n).first) << ", " << format_value(ci->second.at(n).second) << "] |";
      }
      md << '\n';
    }
  }

  md << "\n## Per subject\n\nMean of the per-sequence values over each subject's sequences "
        "(for the pooled dialects, `lve_codetalker` and `mve_pooled`, this is a mean of per-sequence values, not the pooled value).\n\n";
  metric_table_header(md, "| method | subject | sequences |", "|---|---|---:|", metrics);
  for (const auto& r : m.subjects) {
    md << "| " << md_escape(r.method) << " | " << md_escape(r.subject) << " | " << r.n << " |";
    for (const auto& n : metrics) md << ' ' << value_or_dash(r.mean, n) << " |";
    md << '\n';
  }

  if (!m.breakdown.empty()) {
    md << "\n## By emotion and intensity\n\nEach group's sequences aggregated as the summary aggregates all of them "
          "(3D MEAD's codes, ProbTalk3D's tables).\n\n";
    metric_table_header(md, "| method | by | group | sequences |", "|---|---|---|---:|", metrics);
    for (const auto& [method, r] : m.breakdown) {
      md << "| " << md_escape(method) << " | " << r.kind << " | " << md_escape(r.group) << " | " << r.sequences << " |";
      for (const auto& n : metrics) md << ' ' << value_or_dash(r.values, n) << " |";
      md << '\n';
    }
  }

  md << "\n## Per sequence\n\n";
  for (const auto& x : m.methods) {
    md << "<details><summary>" << html_escape(x.name) << ": " << x.sequences.size() << " sequences</summary>\n\n";
    metric_table_header(md, "| sequence | subject | frames | frames dropped |", "|---|---|---:|---:|", metrics);
    for (const auto& s : x.sequences) {
      md << "| " << md_escape(s.id) << " | " << md_escape(s.subject) << " | " << s.frames << " | " << s.dropped << " |";
      for (const auto& n : metrics) md << ' ' << value_or_dash(s.values, n) << " |";
      md << '\n';
    }
    md << "\n</details>\n\n";
  }

  md << "## Provenance\n\n";
  for (const auto& x : m.methods) {
    md << "### " << x.name << "\n\n";
    for (const auto& [k, v] : x.provenance) md << "- **" << k << "**: " << v << '\n';
    md << '\n';
  }
  if (!m.figures.empty()) {
    md << "## Figures\n\n";
    for (const auto& f : m.figures) md << "![" << f.caption << "](" << f.file_name << ")\n\n" << f.caption << "\n\n";
  }
  return md.str();
}

}  // namespace lipbench::reports
