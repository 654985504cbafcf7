#pragma once
/// \file eval_result.hpp
/// The result JSON of `lipbench eval` (docs/CLI.md "Result JSON") put together from its two
/// halves, so that a job split into shards (docs/SCALE.md) gives, once merged, the very bytes of
/// one unsharded run:
/// - the **context**: everything the result says that does not come from scoring — the data block
///   (with the manifest hash of every scored sequence), the prediction settings, the regions and
///   the lip source, missing and unmatched ids, coverage, the model record, the protocol's regions,
///   the warnings raised before scoring and after it. Every shard of a job computes the same
///   context (it loads the same data and lists the same predictions);
/// - what **scoring** found (EvalScored): one metrics::SequenceOutcome per scored file (values,
///   pooled sums and frame counts, strides, rates), each file's dtype, the rates a prediction was
///   interpolated from, the engine's warnings.
///
///   nlohmann::json ctx = ...;                     // evaluate.cpp: eval_context (internal)
///   EvalScored s = ...;                           // the engine's outcome, with the dtypes
///   nlohmann::json result = assemble_eval_result(ctx, s, "lipbench eval ...", {}, &notes);
///
/// `eval` without a shard builds its result with this function; `merge` builds the merged result
/// with it from the shards' contexts and their EvalScored put end to end, so both apply the same
/// floating-point operations in the same order (metrics::aggregate over the sequences in order).
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "metrics/scoring_engine.hpp"
#include "pipeline/sample_metrics.hpp"

namespace lipbench::pipeline {

/// What scoring found, per scored file in the job's order (sorted ids; a sequence's conditions and
/// samples in the listing's order).
struct EvalScored {
  std::vector<metrics::SequenceOutcome> sequences;  ///< the engine's outcome per file
  /// Per file of a prediction folder: its numpy dtype name (io::dtype_name) and whether it is wider
  /// than float32 (rounded on loading); empty for stores.
  std::vector<std::pair<std::string, bool>> dtypes;
  std::set<double> resampled_from;                  ///< the rates --pred-resample interpolated from
  std::vector<std::string> warnings;                ///< the engine's (frames dropped), in file order
  std::string alignment_policy;                     ///< the engine's text ("" with no files)
};

/// The `shard` block's "format" in the result JSON of `eval --shard` (docs/SCALE.md).
inline constexpr const char* kEvalShardFormat = "lipbench-eval-shard-v1";

/// The `shard` block's "ids_sha256": SHA-256 of the job's ids (sorted, distinct), one per line
/// ("id\n" each), lowercase hex.
std::string shard_ids_sha256(const std::vector<std::string>& sorted_ids);

/// EvalScored as JSON that round-trips bit for bit (doubles as JSON numbers; NaN and ±Inf, which
/// JSON lacks, as the strings "nan", "inf", "-inf").
nlohmann::json eval_scored_json(const EvalScored& s);
/// The inverse of eval_scored_json. \throw FormatError(file, ...) naming the field that is wrong
EvalScored eval_scored_from_json(const nlohmann::json& j, const std::string& file);

/// SampleGroups as JSON that round-trips bit for bit: {"per": ..., "sums": {key: [diversity or
/// null, diversity_probtalk3d or null, mee_sum, ce_sum, frames]}}.
nlohmann::json sample_groups_json(const SampleGroups& g);
/// The inverse of sample_groups_json. \throw FormatError(file, ...) naming the field that is wrong
SampleGroups sample_groups_from_json(const nlohmann::json& j, const std::string& file);

/// The result JSON of `context` (its keys: docs/SCALE.md "The shard block") and `scored`, as
/// `eval` writes it; `command` is lipbench.command, `sample_metrics` the "sample_metrics" block
/// (null = none). A note on the interpolation of predictions is appended to `notes` (may be null);
/// `outcome` (may be null) receives the outcome the JSON was written from (summary, alignment), for
/// the tables. \throw nlohmann::json::exception when `context` lacks a key; InputError as aggregate
nlohmann::json assemble_eval_result(const nlohmann::json& context, const EvalScored& scored, const std::string& command,
                                    const nlohmann::json& sample_metrics, std::vector<std::string>* notes,
                                    metrics::EvalOutcome* outcome = nullptr);

}  // namespace lipbench::pipeline
