// `lipbench compare BASE.json NEW.json`: regression check of two eval results for CI. Exit 1 when
// a metric got worse beyond the tolerance (or a metric / sequence of BASE is missing in NEW); exit 2
// when the two are results of different datasets or protocols (unless --allow-dataset-change).
#include <cstdio>
#include <fstream>
#include <memory>
#include <vector>
#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/json_file.hpp"
#include "metrics/sequence_scorer.hpp"
#include "reports/compare.hpp"

namespace lipbench::cli {
namespace {

struct CompareArgs {
  std::string base, now, tolerance = "1%", metrics, markdown, json;
  bool per_sequence = false, strict_provenance = false, allow_dataset_change = false, quiet = false;
};

void run_compare(const CompareArgs& a) {
  // The Markdown goes to stdout unless an output file already goes there (or --quiet).
  const bool output_on_stdout = check_stdout_outputs({{"--markdown", a.markdown}, {"--json", a.json}});
  reports::CompareOptions opt;
  opt.tolerance = reports::parse_tolerance_spec(a.tolerance);
  opt.per_sequence = a.per_sequence;
  opt.strict_provenance = a.strict_provenance;
  opt.allow_dataset_change = a.allow_dataset_change;
  if (!a.metrics.empty() && a.metrics != "all") opt.metrics = metrics::parse_metric_list(a.metrics);
  nlohmann::json b = io::read_json_file(a.base), n = io::read_json_file(a.now);
  reports::Comparison c = reports::compare_results(b, n, opt, a.base, a.now);
  const std::string md = reports::comparison_markdown(c);
  OutputSet files;
  if (!a.markdown.empty()) files.add(a.markdown, md);
  if (!a.json.empty()) files.add(a.json, reports::comparison_json(c).dump(2) + "\n");
  files.commit();
  if (!a.quiet && !output_on_stdout) std::fputs(md.c_str(), stdout);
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
  c->add_option("--tolerance", a->tolerance,
                "Allowed worsening: '1%' (relative), '0.01' (absolute, each metric's unit), or per metric "
                "'lip_max=0.05,lve_codetalker=2%' (others keep the default)")
      ->capture_default_str();
  c->add_option("--metrics", a->metrics, "Compare only these metrics (comma list; default all of BASE)");
  c->add_flag("--per-sequence", a->per_sequence, "Also fail when any single sequence got worse beyond the tolerance");
  c->add_flag("--strict-provenance", a->strict_provenance,
              "Exit 1 when any provenance field differs (data hash, region hash, dialect, protocol, version...)");
  c->add_flag("--allow-dataset-change", a->allow_dataset_change,
              "Compare results of different datasets or protocols (data.layout, split, fps, sha256, protocol.name); "
              "without it they exit 2");
  c->add_option("--markdown", a->markdown, "Also write the Markdown summary here ('-' = stdout)");
  c->add_option("--json", a->json, "Also write the comparison as JSON here ('-' = stdout, instead of the Markdown)");
  c->add_flag("--quiet", a->quiet, "No Markdown on stdout (the regression line still goes to stderr)");
  c->callback([a] { run_compare(*a); });
}

}  // namespace lipbench::cli
