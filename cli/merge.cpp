// `lipbench merge A.json B.json ... --json all.json`: the results of the shards of one job
// (`eval --shard K/N`, docs/SCALE.md) into the result one unsharded run gives, byte for byte apart
// from lipbench.command. The work is pipeline::merge_results; this file parses flags, prints and
// writes.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "pipeline/merge.hpp"
#include "reports/tables.hpp"

namespace lipbench::cli {
namespace {

struct MergeArgs {
  std::vector<std::string> inputs;
  std::string json, csv, markdown;
  bool quiet = false;
};

void run_merge(const MergeArgs& a) {
  const bool output_on_stdout = check_stdout_outputs({{"--json", a.json}, {"--csv", a.csv}, {"--markdown", a.markdown}});
  pipeline::MergeOutcome m = pipeline::merge_results(pipeline::read_merge_inputs(a.inputs), g_command_line);
  if (!m.eval && (!a.csv.empty() || !a.markdown.empty()))
    throw OptionError(a.csv.empty() ? "markdown" : "csv", "is written for eval shards only, not for " + m.kind + " results");
  // Everything is computed before anything is written, and written as one set (core/atomic_file.hpp).
  OutputSet files;
  if (!a.json.empty()) files.add(a.json, m.json.dump(2) + "\n");
  if (m.eval && !a.csv.empty()) files.add(a.csv, reports::sequences_csv(*m.eval));
  if (m.eval && !a.markdown.empty()) files.add(a.markdown, reports::summary_markdown({{m.method, m.eval->summary}}, m.eval->metrics));
  files.commit();
  print_messages(m.notes, m.warnings, a.quiet);  // the job's warnings, as the unsharded eval prints them
  if (a.quiet || output_on_stdout || !m.eval) return;
  print_eval_summary(*m.eval, m.json);  // as the unsharded eval prints it
}

}  // namespace

void add_merge(CLI::App& app) {
  auto a = std::make_shared<MergeArgs>();
  auto* c = app.add_subcommand("merge",
                               "Merge the result JSONs of the shards of one job (eval --shard K/N) into the result of "
                               "the unsharded run (docs/SCALE.md)");
  c->add_option("RESULTS", a->inputs, "The shards' result JSONs, one per shard, in any order")->required();
  c->add_option("--json", a->json, "Write the merged result JSON here ('-' = stdout)");
  c->add_option("--csv", a->csv, "Eval shards: write one CSV row per sequence plus a summary row here ('-' = stdout)");
  c->add_option("--markdown", a->markdown, "Eval shards: write the summary table (Markdown) here ('-' = stdout)");
  c->add_flag("--quiet", a->quiet, "No summary on stdout, no notes on stderr");
  c->callback([a] { run_merge(*a); });
}

}  // namespace lipbench::cli
