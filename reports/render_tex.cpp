// report.tex from the report model (report_model.hpp): the summary as a booktabs tabular.
#include <sstream>

#include "metrics/sequence_scorer.hpp"
#include "reports/escape.hpp"
#include "reports/report_model.hpp"
#include "reports/tables.hpp"

namespace lipbench::reports {

std::string render_latex(const ReportModel& m) {
  const auto& metrics = m.metrics;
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
  for (size_t r = 0; r < m.methods.size(); ++r) {
    const ReportMethod& x = m.methods[r];
    t << tex_escape(x.name);
    for (const auto& n : metrics) {
      auto it = x.summary.find(n);
      std::string v = it == x.summary.end() ? "--" : tex_escape(format_value(it->second));
      t << " & " << (m.is_best(n, r) ? "\\textbf{" + v + "}" : v);
    }
    t << " \\\\\n";
  }
  if (!m.published.empty()) {
    t << "\\midrule\n";
    for (const auto& pt : m.published)
      for (const auto& [name, vals] : pt.rows) {
        t << "\\textit{" << tex_escape(name) << "} (published)";
        for (const auto& n : metrics) t << " & " << (vals.count(n) ? "\\textit{" + tex_escape(format_value(vals.at(n))) + "}" : "--");
        t << " \\\\\n";
      }
  }
  t << "\\bottomrule\n\\end{tabular}\n";
  // The models behind the rows as comments: the tabular is \input into a paper's table, where a
  // SHA-256 has no place, but the file should still say where its numbers came from.
  auto comment = [&](std::string s) {
    for (char& c : s)
      if (c == '\n' || c == '\r') c = ' ';  // a line break would end the comment
    t << "% " << s << '\n';
  };
  if (!m.model_note.empty()) comment(m.model_note);
  if (!m.first_token_note.empty()) comment(m.first_token_note);
  return t.str();
}

}  // namespace lipbench::reports
