#pragma once
/// \file leaderboard.hpp
/// The leaderboard job: fit and predict the named baselines (cached in a work folder), evaluate
/// them and any given prediction folders with pipeline::evaluate_predictions, and write one table
/// (docs/BASELINES.md): <out>/leaderboard.md, .csv, .json and <method>.json per method.
///
///   pipeline::LeaderboardRequest r;
///   r.data = "data/synth";  r.methods = {"static", "ridge", "pred/imitator"};  r.out = "lb";
///   r.on_note = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
///   std::string table = pipeline::run_leaderboard(r).markdown;
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/evaluate.hpp"
#include "pipeline/shard.hpp"

namespace lipbench::pipeline {

struct LeaderboardRequest {
  std::string data;                  ///< any layout the evaluation reads
  std::string split = "test";
  std::vector<std::string> methods;  ///< baseline names (static, mean, ridge, retrieval) or prediction folders/stores
  /// Models to run first (`--models name=path,...`): each is run on the split by pipeline::run
  /// (any family, its official condition rule) into <work>/models/<name>/ and scored under `name`.
  std::vector<std::pair<std::string, std::string>> models;
  std::string work;                  ///< cache of fitted models and predictions; empty = <out>/work
  std::string out;                   ///< output folder
  std::string metrics = "all";
  /// How given prediction folders are read and checked, as eval reads them: condition, data_fps,
  /// pred_fps (+ given), pred_units, pred_offsets, no_sanity_checks, require_complete. Baselines'
  /// own predictions are lipbench's (metres, 30 fps, one condition): only data_fps and
  /// require_complete apply to them.
  EvalRequest predictions;
  int threads = 0;                   ///< evaluation threads, 0 = all cores
  bool progress = true;              ///< progress bars while fitting and predicting
  std::string command_line;          ///< recorded in every JSON
  /// Also write <out>/leaderboard_as_printed.md: every method's metrics in the scale the preset's
  /// paper prints them (pipeline/printed_scale.hpp). Needs predictions.protocol, else OptionError("as_printed").
  bool as_printed = false;
  std::function<void(const std::string&)> on_note;  ///< timing notes as they happen (may be empty)
  /// --shard: fit, run and score only this shard's share of the methods (leaderboard_method_ids,
  /// sorted), write their <method>.json into `out` and the shard's result
  /// leaderboard.shard-KKKK-of-NNNN.json instead of the table (pipeline/merge_leaderboard.hpp
  /// joins the shards into it). None = every method.
  std::optional<Shard> shard;
};

/// The ids the shards of a leaderboard split, one per method in table order: each --methods entry
/// as given (a baseline name or a prediction path), then "model:NAME" for each --models NAME=FILE.
std::vector<std::string> leaderboard_method_ids(const LeaderboardRequest& r);

/// One scored method: its row of the table and its result.
struct LeaderboardRow {
  std::string name;                       ///< the table's name (unique: "_2" for a repeated one)
  std::map<std::string, double> summary;  ///< metric → value
  std::set<std::string> sequences;        ///< the sequence ids it was scored on
  std::vector<std::string> metrics;       ///< the metrics its evaluation computed, in order
  nlohmann::json method;                  ///< its entry of leaderboard.json's "methods" (without same_sequences)
  nlohmann::json result;                  ///< its result JSON (<name>.json)
};

/// The leaderboard's files from its rows in table order (the † marks, the best per metric).
struct LeaderboardFiles {
  std::string markdown, csv, json;  ///< leaderboard.md, .csv, .json
  std::string as_printed_markdown;  ///< leaderboard_as_printed.md (with `as_printed`)
};
LeaderboardFiles leaderboard_files(const std::vector<LeaderboardRow>& rows, const std::string& data, const std::string& split,
                                   const std::string& command_line, bool as_printed);

struct LeaderboardResult {
  std::string markdown;               ///< the table written to leaderboard.md ("" for a shard)
  std::vector<std::string> warnings;  ///< each method's evaluation warnings, prefixed with its name
  std::string as_printed_markdown;    ///< with LeaderboardRequest::as_printed: leaderboard_as_printed.md
  std::string shard_file;             ///< a shard: the result written (<out>/leaderboard.shard-KKKK-of-NNNN.json)
  std::vector<std::string> shard_methods;  ///< a shard: the ids of the methods it scored
};

/// Runs the job and writes its files (each atomically, after everything is computed).
/// \throw InputError naming the method, flag or file; IOError when a folder cannot be created
LeaderboardResult run_leaderboard(const LeaderboardRequest& r);

}  // namespace lipbench::pipeline
