#pragma once
/// \file merge_ablation.hpp
/// The shards of `lipbench ablate refs|stages --shard K/N` and their exact merge into Tables 1 and 2
/// (docs/SCALE.md "Sharded runs and sweeps", docs/ADAPT.md). The sweep's jobs
/// (pipeline::ablation_jobs: one per reference count, or the initial style and the two-stage
/// adaptation) are split by their sorted ids (pipeline/shard.hpp); a shard writes its variants'
/// pred/<key>/, results/<key>.json and logs/<key>.log.json into the common output folder (as the
/// unsharded sweep writes them) and, last, its result `ablation.shard-KKKK-of-NNNN.json`:
///   {"format": "lipbench-ablation-shard-v1", "kind", "provenance" (ablate's, as in table*.json),
///    "jobs": [{"id", "rows"}] (every job of the sweep, in run order),
///    "results": {key: the variant's result JSON},
///    "shard": {"kind": "ablate", "index", "count", "unit": "adaptation job", "jobs": [its job ids]}}
///
///   reports::AblationFiles f = pipeline::merge_ablation_files(shards, command_line);
///   write_file_atomic("abl/table1.json", f.json);   // also f.markdown, f.csv, f.latex
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/shard.hpp"
#include "reports/ablation_table.hpp"

namespace lipbench::pipeline {

/// The value of a shard result's "format".
inline constexpr const char* kAblationShardFormat = "lipbench-ablation-shard-v1";

/// "ablation.shard-0002-of-0004.json".
std::string ablation_shard_name(const Shard& s);

/// Whether `j` is the result of an `ablate --shard` ("format": "lipbench-ablation-shard-v1").
bool is_ablation_shard(const nlohmann::json& j);

/// The four table files of the unsharded sweep (table1.* for refs, table2.* for stages), equal
/// byte for byte but for provenance.lipbench.command (`command_line`; shard 1's when empty).
/// Refused (FormatError naming the file and the field): not an ablate shard; shards of
/// different splits into N, an index twice, a shard missing (its file named); shards that differ
/// in kind, jobs or provenance (model, data, subject, seed, settings, reference draw: the first
/// field is named); a variant given by two shards or by none; a shard whose jobs or results are
/// not its share of the sweep.
reports::AblationFiles merge_ablation_files(const std::vector<std::pair<std::string, nlohmann::json>>& shards,
                                            const std::string& command_line = "");

/// The table JSON of the unsharded sweep (table1.json / table2.json parsed): merge_ablation_files's
/// `json`. Written with dump(1) + "\n" it is that file byte for byte (but for the command).
nlohmann::json merge_ablation_results(const std::vector<std::pair<std::string, nlohmann::json>>& shards,
                                      const std::string& command_line = "");

}  // namespace lipbench::pipeline
