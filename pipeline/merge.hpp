#pragma once
/// \file merge.hpp
/// `lipbench merge`: the results of the shards of one job (docs/SCALE.md "Merge") put together
/// into the result one unsharded run gives, byte for byte apart from `lipbench.command`. The kind
/// of the inputs (eval shard results; more kinds are added as one entry each of the table in
/// merge.cpp) is recognised from their JSON.
///
///   std::vector<pipeline::MergeInput> in = pipeline::read_merge_inputs({"s1.json", "s2.json"});
///   pipeline::MergeOutcome m = pipeline::merge_results(in, "lipbench merge s1.json s2.json --json all.json");
///   write_file_atomic("all.json", m.json.dump(2) + "\n");
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "metrics/scoring_engine.hpp"

namespace lipbench::pipeline {

/// One input of a merge: its JSON and the name errors give it (its path, or "results[2]" for a
/// JSON handed over in memory).
struct MergeInput {
  std::string file;
  nlohmann::json json;
};

/// What a merge made.
struct MergeOutcome {
  std::string kind;                             ///< the kind of the inputs, e.g. "eval shard"
  nlohmann::json json;                          ///< the merged result
  std::optional<metrics::EvalOutcome> eval;     ///< eval shards: the merged outcome (summary, CSV, Markdown)
  std::string method;                           ///< eval shards: the name of the prediction folder (tables)
  std::vector<std::string> notes;               ///< informational lines
  std::vector<std::string> warnings;            ///< what the user should look at
};

/// Reads each file (io::read_json_file). \throw InputError / FormatError naming the file
std::vector<MergeInput> read_merge_inputs(const std::vector<std::string>& files);

/// Recognises the kind of `inputs` and merges them; `command` becomes the merged lipbench.command.
/// \throw InputError(file, "field: reason") for an input that is not a result merge knows, of
///        another kind than the first, or that does not fit the others (exit 2)
MergeOutcome merge_results(const std::vector<MergeInput>& inputs, const std::string& command);

/// The shards of one `eval --shard K/N` job, in any order, into the result of the unsharded eval.
/// Refused, naming the file and the field: a JSON without an eval `shard` block; shards of
/// different lipbench versions (or of another version than this one), shard counts, jobs (the
/// number or hash of the sequence ids), protocols, metrics, regions, lip sources, data (path,
/// layout, rate, manifest hash of the whole job), prediction settings, model records
/// (prediction_provenance.model_sha256); two inputs of one shard (they overlap); a shard missing.
/// \throw InputError(file, "field: ...")
MergeOutcome merge_eval_shards(const std::vector<MergeInput>& inputs, const std::string& command);

}  // namespace lipbench::pipeline
