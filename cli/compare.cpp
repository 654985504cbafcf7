// `lipbench compare BASE.json NEW.json`: regression check of two eval results for CI. Exit 1 when
// a metric got worse beyond the tolerance (or a metric / sequence of BASE is missing in NEW).
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/json_file.hpp"
#include "metrics/evaluate.hpp"
#include "reports/compare.hpp"

namespace lipbench::cli {
namespace {

struct CompareArgs {
  std::string base, now, tolerance = "2%", metrics, markdown;
  bool per_sequence = false;
};

void run_compare(const CompareArgs& a) {
  reports::CompareOptions opt;
  opt.tolerance = reports::parse_tolerance(a.tolerance);
  opt.per_sequence = a.per_sequence;
  if (!a.metrics.empty() && a.metrics != "all") opt.metrics = metrics::parse_metric_list(a.metrics);
  nlohmann::json b = io::read_json_file(a.base), n = io::read_json_file(a.now);
  reports::Comparison c = reports::compare_results(b, n, opt, a.base, a.now);
  std::string md = reports::comparison_markdown(c);
  if (!a.markdown.empty()) write_file_atomic(a.markdown, md);
  std::fputs(md.c_str(), stdout);
  if (c.regression) {
    std::fflush(stdout);
    std::fprintf(stderr, "lipbench compare: regression: %s\n", c.reasons.empty() ? "" : c.reasons.front().c_str());
    g_exit_code = 1;
  }
}

}  // namespace

void add_compare(CLI::App& app) {
  auto a = std::make_shared<CompareArgs>();
  auto* c = app.add_subcommand("compare", "Compare two eval result JSONs; exit 1 when a metric got worse (CI regression check)");
  c->add_option("BASE", a->base, "Result JSON of the reference run")->required();
  c->add_option("NEW", a->now, "Result JSON of the new run")->required();
  c->add_option("--tolerance", a->tolerance, "Allowed worsening: relative '2%' or absolute '0.01' (metric units)")->capture_default_str();
  c->add_option("--metrics", a->metrics, "Compare only these metrics (comma list; default all of BASE)");
  c->add_flag("--per-sequence", a->per_sequence, "Also fail when any single sequence got worse beyond the tolerance");
  c->add_option("--markdown", a->markdown, "Also write the Markdown summary here");
  c->callback([a] { run_compare(*a); });
}

}  // namespace lipbench::cli
