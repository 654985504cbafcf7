// report.html from the report model (report_model.hpp): one self-contained page (inline CSS,
// PNGs as data URIs).
#include <sstream>

#include "metrics/sequence_scorer.hpp"
#include "reports/escape.hpp"
#include "reports/report_model.hpp"
#include "reports/tables.hpp"

namespace lipbench::reports {
namespace {

const char* kCss = R"(body{font-family:-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:2em auto;max-width:1340px;color:#222;padding:0 1em}
h1{font-size:1.7em}h2{margin-top:1.6em;border-bottom:1px solid #ddd;padding-bottom:.2em}
div.wide{overflow-x:auto;max-width:100%}table{border-collapse:collapse;margin:.6em 0;font-size:.85em}th,td{border:1px solid #ccc;padding:.3em .6em}
th{background:#f3f3f3}caption{text-align:left;font-weight:600;padding:.3em 0}td.num{text-align:right;font-variant-numeric:tabular-nums}tr.published td{color:#555;font-style:italic;background:#fafafa}
td.best{font-weight:bold}.ci{color:#666;font-size:.85em}details{margin:.6em 0}summary{cursor:pointer;font-weight:600}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{color:#555;font-size:.9em}
dl.prov{display:grid;grid-template-columns:max-content auto;gap:.2em 1em;font-size:.88em}dl.prov dt{font-weight:600}dl.prov dd{margin:0;word-break:break-all}
.note{color:#555;font-size:.9em})";

std::string value_cell(const std::map<std::string, double>& values, const std::string& metric) {
  return "<td class=\"num\">" + (values.count(metric) ? html_escape(format_value(values.at(metric))) : std::string("–")) +
         "</td>";
}

}  // namespace

std::string render_html(const ReportModel& m) {
  const auto& metrics = m.metrics;
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" << html_escape(m.title)
    << "</title>\n<style>" << kCss << "</style></head><body>\n";
  h << "<h1>" << html_escape(m.title) << "</h1>\n<p class=\"note\">↓ lower is better, →0 closer to zero is better; "
       "best value per column in bold. Hover a header for the metric's definition.</p>\n";
  if (m.ablation) h << "<h2>" << html_escape(ablation_caption(*m.ablation)) << "</h2>\n" << ablation_html(*m.ablation);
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
  for (size_t r = 0; r < m.methods.size(); ++r) {
    const ReportMethod& x = m.methods[r];
    h << "<tr><td>" << html_escape(m.row_name(r)) << " <span class=\"ci\">(" << x.sequences.size() << " seq.)</span></td>";
    for (const auto& n : metrics) {
      auto it = x.summary.find(n);
      h << "<td class=\"num" << (m.is_best(n, r) ? " best" : "") << "\">"
        << (it == x.summary.end() ? "–" : html_escape(format_value(it->second)));
      auto ci_it = m.ci.find(x.name);
      if (ci_it != m.ci.end() && ci_it->second.count(n))
        h << "<br><span class=\"ci\">[" << format_value(ci_it->second.at(n).first) << ", "
          << format_value(ci_it->second.at(n).second) << "]</span>";
      h << "</td>";
    }
    h << "</tr>\n";
  }
  for (const auto& t : m.published)
    for (const auto& [name, vals] : t.rows) {
      // the table's title is in the note under the table (and on hover): a long one here made
      // the rows many lines tall
      h << "<tr class=\"published\"><td title=\"" << html_escape(t.title) << "\">" << html_escape(name)
        << " <small>(published, not re-measured)</small></td>";
      for (const auto& n : metrics) h << value_cell(vals, n);
      h << "</tr>\n";
    }
  h << "</table>\n";
  if (!m.coverage_note.empty()) h << "<p class=\"note\">" << html_escape(m.coverage_note) << "</p>\n";
  // The notes quote method names in Markdown backticks; HTML shows them as <code>.
  auto code_spans = [](const std::string& s) {
    std::string o;
    bool open = false;
    for (char c : s) {
      if (c == '`') {
        o += open ? "</code>" : "<code>";
        open = !open;
      } else {
        o += html_escape(std::string(1, c));
      }
    }
    return o + (open ? "</code>" : "");
  };
  if (!m.model_note.empty()) h << "<p class=\"note\">" << code_spans(m.model_note) << "</p>\n";
  if (!m.first_token_note.empty()) h << "<p class=\"note\"><strong>" << code_spans(m.first_token_note) << "</strong></p>\n";
  if (!m.ci.empty())
    h << "<p class=\"note\">Brackets: 95 % percentile-bootstrap confidence interval of the mean over sequences ("
      << m.bootstrap << " resamples, seed " << m.seed << ").</p>\n";
  for (const auto& t : m.published)
    h << "<p class=\"note\">Published rows: " << html_escape(t.title) << (t.source.empty() ? "" : ", " + html_escape(t.source))
      << ". " << html_escape(t.note) << "</p>\n";

  h << "<h2>Per subject</h2>\n<p class=\"note\">Mean of the per-sequence values over each subject's sequences.</p>\n<table>\n";
  header_row(h, {"method", "subject", "sequences"});
  for (const auto& r : m.subjects) {
    h << "<tr><td>" << html_escape(r.method) << "</td><td>" << html_escape(r.subject) << "</td><td class=\"num\">" << r.n
      << "</td>";
    for (const auto& n : metrics) h << value_cell(r.mean, n);
    h << "</tr>\n";
  }
  h << "</table>\n";
  if (!m.breakdown.empty()) {
    h << "<h2>By emotion and intensity</h2>\n<p class=\"note\">Each group's sequences aggregated as the summary aggregates "
         "all of them.</p>\n<table>\n";
    header_row(h, {"method", "by", "group", "sequences"});
    for (const auto& [method, r] : m.breakdown) {
      h << "<tr><td>" << html_escape(method) << "</td><td>" << r.kind << "</td><td>" << html_escape(r.group)
        << "</td><td class=\"num\">" << r.sequences << "</td>";
      for (const auto& n : metrics) h << value_cell(r.values, n);
      h << "</tr>\n";
    }
    h << "</table>\n";
  }

  if (!m.figures.empty()) {
    h << "<h2>Figures</h2>\n";
    for (const auto& f : m.figures)
      h << "<figure><img alt=\"" << html_escape(f.caption) << "\" src=\"data:image/png;base64," << base64(f.png)
        << "\"><figcaption>" << html_escape(f.caption) << "</figcaption></figure>\n";
  }

  // The viewer goes here, after the tables are wrapped below (its script is not scanned for "<table").
  const std::string viewer_mark = "<!--lipbench-viewer-->";
  if (!m.viewer_html.empty()) h << viewer_mark;
  h << "<h2>Per sequence</h2>\n";
  for (const auto& x : m.methods) {
    h << "<details><summary>" << html_escape(x.name) << ": " << x.sequences.size() << " sequences</summary>\n<table>\n";
    header_row(h, {"sequence", "subject", "frames", "frames dropped"});
    for (const auto& s : x.sequences) {
      h << "<tr><td>" << html_escape(s.id) << "</td><td>" << html_escape(s.subject) << "</td><td class=\"num\">" << s.frames
        << "</td><td class=\"num\">" << s.dropped << "</td>";
      for (const auto& n : metrics) h << value_cell(s.values, n);
      h << "</tr>\n";
    }
    h << "</table></details>\n";
  }
  h << "<h2>Provenance</h2>\n";
  for (const auto& x : m.methods) {
    h << "<h3>" << html_escape(x.name) << "</h3>\n<dl class=\"prov\">\n";
    for (const auto& [k, v] : x.provenance) h << "<dt>" << html_escape(k) << "</dt><dd>" << html_escape(v) << "</dd>\n";
    h << "</dl>\n";
  }
  h << "</body></html>\n";
  // Every table in a horizontally scrolling box: a wide table (many metrics) never runs off the
  // page or gets cut off; it scrolls inside the page instead.
  std::string html = h.str();
  for (size_t p = 0; (p = html.find("<table", p)) != std::string::npos; p += 22) html.insert(p, "<div class=\"wide\">");
  for (size_t p = 0; (p = html.find("</table>", p)) != std::string::npos; p += 14) html.insert(p + 8, "</div>");
  if (!m.viewer_html.empty()) {
    const size_t at = html.find(viewer_mark);
    html.replace(at, viewer_mark.size(), m.viewer_html);
  }
  return html;
}

}  // namespace lipbench::reports
