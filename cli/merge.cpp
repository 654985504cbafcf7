// `lipbench merge A.json B.json ... --json all.json`: the results of the shards of one job
// (`eval`, `run`, `ablate` or `leaderboard` with `--shard K/N`, docs/SCALE.md) into what one
// unsharded run writes, byte for byte apart from the command line. The work is pipeline::merge_results; this file parses flags, prints and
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
  std::string json, csv, markdown, latex;
  bool quiet = false;
};

void run_merge(const MergeArgs& a) {
  const bool output_on_stdout =
      check_stdout_outputs({{"--json", a.json}, {"--csv", a.csv}, {"--markdown", a.markdown}, {"--latex", a.latex}});
  pipeline::MergeOutcome m = pipeline::merge_results(pipeline::read_merge_inputs(a.inputs), g_command_line);
  // Tables: eval shards give the summary and the per-sequence CSV; ablate and leaderboard shards
  // the files their unsharded job writes; run records none.
  if (!a.csv.empty() && !m.eval && m.csv_text.empty())
    throw OptionError("csv", "is written for eval, ablate and leaderboard shards, not for " + m.kind + "s");
  if (!a.markdown.empty() && !m.eval && m.markdown_text.empty())
    throw OptionError("markdown", "is written for eval, ablate and leaderboard shards, not for " + m.kind + "s");
  if (!a.latex.empty() && m.latex_text.empty()) throw OptionError("latex", "is written for ablate shards only, not for " + m.kind + "s");
  // Everything is computed before anything is written, and written as one set (core/atomic_file.hpp).
  OutputSet files;
  if (!a.json.empty()) files.add(a.json, m.json_text.empty() ? m.json.dump(2) + "\n" : m.json_text);
  if (!a.csv.empty()) files.add(a.csv, m.eval ? reports::sequences_csv(*m.eval) : m.csv_text);
  if (!a.markdown.empty())
    files.add(a.markdown, m.eval ? reports::summary_markdown({{m.method, m.eval->summary}}, m.eval->metrics) : m.markdown_text);
  if (!a.latex.empty()) files.add(a.latex, m.latex_text);
  files.commit();
  print_messages(m.notes, m.warnings, a.quiet);  // the job's warnings, as the unsharded eval prints them
  if (!m.eval && !a.quiet && !output_on_stdout) {
    std::printf("merged %zu %ss\n", a.inputs.size(), m.kind.c_str());
    return;
  }
  if (a.quiet || output_on_stdout || !m.eval) return;
  print_eval_summary(*m.eval, m.json);  // as the unsharded eval prints it
}

}  // namespace

void add_merge(CLI::App& app) {
  auto a = std::make_shared<MergeArgs>();
  auto* c = app.add_subcommand("merge",
                               "Merge the results of the shards of one job (eval, run, ablate or leaderboard with "
                               "--shard K/N) into what the unsharded run writes (docs/SCALE.md)");
  c->add_option("RESULTS", a->inputs, "The shards' result JSONs, one per shard, in any order")->required();
  c->add_option("--json", a->json, "Write the merged result JSON here ('-' = stdout)");
  c->add_option("--csv", a->csv,
                "Eval shards: one CSV row per sequence plus a summary row; ablate / leaderboard shards: the table's "
                "CSV (table1.csv, leaderboard.csv) ('-' = stdout)");
  c->add_option("--markdown", a->markdown,
                "Eval shards: the summary table; ablate / leaderboard shards: table1.md / leaderboard.md ('-' = stdout)");
  c->add_option("--latex", a->latex, "Ablate shards: the table's LaTeX (table1.tex / table2.tex) ('-' = stdout)");
  c->add_flag("--quiet", a->quiet, "No summary on stdout, no notes on stderr");
  c->callback([a] { run_merge(*a); });
}

}  // namespace lipbench::cli
