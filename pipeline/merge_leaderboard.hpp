#pragma once
/// \file merge_leaderboard.hpp
/// The shards of `lipbench leaderboard --shard K/N` and their exact merge (docs/SCALE.md "Sharded
/// runs and sweeps"). The unit is the method (leaderboard_method_ids: each --methods entry, then
/// each --models NAME): fitting a baseline or running a model and scoring it is a method's whole
/// cost, and a method's result does not depend on the others'. A shard fits, runs and scores its
/// share of the sorted ids, writes their <method>.json into the output folder (as the unsharded
/// leaderboard writes them) and its result `leaderboard.shard-KKKK-of-NNNN.json`:
///   {"format": "lipbench-leaderboard-shard-v1", "lipbench", "settings" (data, split, metrics,
///    the prediction flags, the methods in table order and their names),
///    "rows": {id: {"name", "summary", "sequences", "metrics", "method", "result"}},
///    "shard": {"kind": "leaderboard", "index", "count", "unit": "method", "methods": [its ids]}}
/// ("summary": metric → value, a non-finite value as the string "nan", "inf" or "-inf").
///
///   pipeline::LeaderboardFiles f = pipeline::merge_leaderboard_files(shards, command_line);
///   write_file_atomic("lb/leaderboard.json", f.json);   // also f.markdown, f.csv (f.as_printed_markdown)
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/leaderboard.hpp"
#include "pipeline/shard.hpp"

namespace lipbench::pipeline {

/// The value of a shard result's "format".
inline constexpr const char* kLeaderboardShardFormat = "lipbench-leaderboard-shard-v1";

/// "leaderboard.shard-0002-of-0004.json".
std::string leaderboard_shard_name(const Shard& s);

/// Whether `j` is the result of a `leaderboard --shard` ("format": "lipbench-leaderboard-shard-v1").
bool is_leaderboard_shard(const nlohmann::json& j);

/// A shard's result JSON (run_leaderboard writes it): `ids` and `names` every method's, in table order.
nlohmann::json leaderboard_shard_json(const LeaderboardRequest& r, const std::vector<std::string>& ids,
                                      const std::vector<std::string>& names, const std::vector<LeaderboardRow>& rows);

/// leaderboard.md, .csv, .json (and leaderboard_as_printed.md when the shards were run with
/// --as-printed) of the unsharded leaderboard, byte for byte but for lipbench.command
/// (`command_line`; shard 1's when empty). Refused (FormatError naming the file and the field):
/// not a leaderboard shard; shards of different splits into N, an index twice, one missing (its
/// file named); shards that differ in their settings (data, split, metrics, methods, prediction
/// flags, version: the first field is named); a method scored by two shards or by none; a shard
/// whose methods are not its share.
LeaderboardFiles merge_leaderboard_files(const std::vector<std::pair<std::string, nlohmann::json>>& shards,
                                         const std::string& command_line = "");

/// leaderboard.json of the unsharded leaderboard, parsed (merge_leaderboard_files's `json`;
/// written with dump(2) + "\n" it is that file byte for byte, but for the command).
nlohmann::json merge_leaderboards(const std::vector<std::pair<std::string, nlohmann::json>>& shards,
                                  const std::string& command_line = "");

}  // namespace lipbench::pipeline
