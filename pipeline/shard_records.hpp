#pragma once
/// \file shard_records.hpp
/// The checks every exact merge of shard outputs makes (pipeline/merge_runs.hpp, merge_ablation.hpp,
/// merge_leaderboard.hpp): each input names its shard in a "shard" block
/// {"kind", "index", "count", ...}; the shards are of one split into N, each index once, none
/// missing, and they agree on everything but the fields that are the shard's own.
///
///   std::vector<ShardInput> s = checked_shards(inputs, "run", run_shard_record_name);
///   require_same_settings(s, {"/lipbench/command", "/shard"});
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/shard.hpp"

namespace lipbench::pipeline {

/// One shard's JSON and the file it came from.
struct ShardInput {
  std::string file;
  const nlohmann::json* json = nullptr;
  Shard shard;
};

/// The shard of `j` (its "shard" block: "kind" == `kind`, integers 1 ≤ index ≤ count).
/// \throw FormatError(file, ...) naming the field that is missing or wrong
Shard shard_of(const std::string& file, const nlohmann::json& j, const std::string& kind);

/// The inputs sorted by shard index, checked to be the N shards of one split, each once:
/// \throw FormatError(file, ...) for an empty list (InputName "shards"), a record of another kind,
///        a different "shard.count", an index given twice ("shard.index ... also in F"); for a
///        missing shard, InputError naming the file it would have (`name_of(Shard)` beside the
///        first input)
std::vector<ShardInput> checked_shards(const std::vector<std::pair<std::string, nlohmann::json>>& inputs,
                                       const std::string& kind, const std::function<std::string(const Shard&)>& name_of);

/// Every shard equals the first but for the JSON pointers `own` (each removed, with what it
/// holds, before comparing). \throw FormatError(file, "FIELD differs from F's ...") naming the
/// first field (dotted: model.sha256) in which a shard differs
void require_same_settings(const std::vector<ShardInput>& shards, const std::vector<std::string>& own);

/// "model.sha256" for the JSON pointer "/model/sha256".
std::string dotted(const std::string& pointer);

}  // namespace lipbench::pipeline
