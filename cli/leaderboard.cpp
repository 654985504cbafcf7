// `lipbench leaderboard`: baselines and prediction folders scored with one protocol, one table
// (pipeline/leaderboard.hpp, docs/BASELINES.md).
#include <cstdio>
#include <memory>

#include "cli/commands.hpp"
#include "core/error.hpp"
#include "core/strings.hpp"
#include "pipeline/leaderboard.hpp"

namespace lipbench::cli {

void add_leaderboard(CLI::App& app) {
  struct Args {
    pipeline::LeaderboardRequest r;
    std::string methods, models, shard;
    bool quiet = false;
  };
  auto a = std::make_shared<Args>();
  pipeline::LeaderboardRequest& r = a->r;
  auto* c = app.add_subcommand("leaderboard", "Fit/predict the baselines, evaluate every method, write one table");
  c->add_option("--data", r.data, "Dataset (any layout eval reads)")->required();
  c->add_option("--split", r.split, "Split to evaluate")->capture_default_str();
  c->add_option("--methods", a->methods, "Comma list of baseline names (static,mean,ridge,retrieval) and prediction folders");
  c->add_option("--models", a->models,
                "Comma list NAME=FILE of models to run on the split first (lipbench run: any family, its official "
                "condition rule), each scored as NAME; an unseen subject's several conditions are each one item "
                "unless --condition picks one");
  c->add_option("--work", r.work, "Cache of fitted models and baseline predictions (default <out>/work)");
  c->add_option("--out", r.out, "Output folder: leaderboard.md/.csv/.json and <method>.json")->required();
  c->add_option("--metrics", r.metrics, "all, or a comma list of metric names")->capture_default_str();
  c->add_option("--threads", r.threads, "Evaluation threads (default: all cores); results identical for any count");
  add_protocol_option(c, r.predictions);  // every method, baselines included, with the preset
  add_prediction_options(c, r.predictions);  // for the given prediction folders, as in eval
  c->add_flag("--require-complete", r.predictions.require_complete,
              "Exit 2 when a method lacks a prediction for a sequence of the split (or has one without ground truth)");
  c->add_option("--shard", a->shard,
                "Fit, run and score only shard K of N (K/N, 1-based) of the methods (each --methods entry and each "
                "--models NAME, sorted), writing their <method>.json and leaderboard.shard-KKKK-of-NNNN.json into --out "
                "instead of the table; auto: the task of a Slurm job array. `lipbench merge` joins the shards into "
                "the table (docs/SCALE.md)");
  c->add_flag("--quiet", a->quiet, "No table on stdout, no progress or notes on stderr");
  c->add_flag("--as-printed", r.as_printed,
              "With --protocol: also the metrics in the scale the preset's paper prints them, on stdout and in "
              "leaderboard_as_printed.md (docs/METRICS.md \"The paper's printed scale\")");
  c->callback([a] {
    a->r.methods = split_commas(a->methods);
    for (const std::string& m : split_commas(a->models)) {
      const size_t eq = m.find('=');
      if (eq == std::string::npos) throw InputError("--models", "'" + m + "': give each model as NAME=FILE");
      a->r.models.emplace_back(m.substr(0, eq), m.substr(eq + 1));
    }
    a->r.progress = !a->quiet;
    a->r.command_line = g_command_line;
    if (!a->shard.empty()) a->r.shard = pipeline::parse_shard(a->shard);
    if (!a->quiet) a->r.on_note = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
    const pipeline::LeaderboardResult res = pipeline::run_leaderboard(a->r);
    print_messages({}, res.warnings, false);
    if (a->r.shard) {
      if (a->quiet) return;
      std::string list;
      for (const std::string& m : res.shard_methods) list += (list.empty() ? "" : ", ") + m;
      std::printf("scored %zu method%s (shard %s)%s%s → %s\n", res.shard_methods.size(),
                  res.shard_methods.size() == 1 ? "" : "s", a->r.shard->text().c_str(), list.empty() ? "" : ": ",
                  list.c_str(), res.shard_file.c_str());
      return;
    }
    if (!a->quiet) std::printf("%s%s", res.markdown.c_str(), res.as_printed_markdown.c_str());
  });
}

}  // namespace lipbench::cli
