#pragma once
/// \file commands.hpp
/// Each subcommand lives in its own file and registers itself on the app. A subcommand's
/// callback does the work; errors derived from lipbench::Error propagate to main(), which prints
/// one line and exits 2.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace lipbench::metrics {
struct EvalOutcome;
}
namespace lipbench::pipeline {
struct EvalRequest;
struct AdaptRequest;
}

namespace lipbench::cli {

/// The exit code the running subcommand asks for (0 unless it sets it, e.g. compare → 1).
extern int g_exit_code;
/// The command line as typed, for the provenance block of result files.
extern std::string g_command_line;

/// --regions, --lip-pair, --landmarks, --mesh, --landmark-ids (eval, plot) into `r`.
void add_region_options(CLI::App* c, pipeline::EvalRequest& r);

/// --condition, --data-fps, --pred-fps, --pred-units, --pred-offsets, --no-sanity-checks into `r`
/// (eval, leaderboard, plot, report): how the predictions are stored and matched.
void add_prediction_options(CLI::App* c, pipeline::EvalRequest& r);

/// `--protocol` (pipeline::protocol_presets()), shared by eval and leaderboard.
void add_protocol_option(CLI::App* c, pipeline::EvalRequest& r);

/// The summary `eval` prints on stdout: what the mean is over and the alignment, the metrics'
/// table, the sample metrics' rows of `result` (its result JSON). `merge` prints the same.
void print_eval_summary(const metrics::EvalOutcome& out, const nlohmann::json& result);

/// A pipeline's notes (unless `quiet`) and warnings ("warning: ...") on stderr, one per line.
void print_messages(const std::vector<std::string>& notes, const std::vector<std::string>& warnings, bool quiet);

/// Adds --model (required), --data, --subject, --seed, --stages, --epochs, --lr, --basis-lr,
/// --lambda-mse, --lambda-vel, --lambda-lip, --condition, --order, --threads; with `adapt_only`
/// also --refs, --ref-sentences, --out (required) and the hidden --features-npz (adapt, ablate).
void add_adapt_options(CLI::App* c, pipeline::AdaptRequest& a, bool adapt_only);

void add_inspect(CLI::App& app);
void add_eval(CLI::App& app);
void add_synth(CLI::App& app);
void add_preprocess(CLI::App& app);
void add_pack(CLI::App& app);
void add_baseline(CLI::App& app);
void add_leaderboard(CLI::App& app);
void add_plot(CLI::App& app);
void add_report(CLI::App& app);
void add_compare(CLI::App& app);
void add_run(CLI::App& app);
void add_adapt(CLI::App& app);
void add_ablate(CLI::App& app);
void add_merge(CLI::App& app);

}  // namespace lipbench::cli
