#pragma once
/// \file ablate.hpp
/// The Imitator paper's adaptation ablations end to end on any dataset and model (docs/ADAPT.md): Table 1
/// (number of reference sequences, `kind = "refs"`) and Table 2 (adaptation stages,
/// `kind = "stages"`), with their lip-distance figures. Each variant is adapted
/// (pipeline/adapt.hpp), predicts the subject's test sentences and is scored by
/// pipeline::evaluate_predictions. Writes the output folder (tables, figure, results/, pred/,
/// logs/) as one unit: built in <out>.tmp-<pid>/ and moved into place.
///
///   pipeline::AblateRequest r;
///   r.kind = "stages";  r.adapt.model = "imitator.safetensors";  r.adapt.data = "data/synth";
///   r.adapt.subject = "S";  r.out = "ablation/";
///   std::printf("%s", pipeline::run_ablate(r).table_markdown.c_str());
#include <optional>
#include <string>
#include <vector>

#include "pipeline/adapt.hpp"
#include "pipeline/shard.hpp"

namespace lipbench::pipeline {

struct AblateRequest {
  AdaptRequest adapt;                   ///< model, data, subject, seed, stages/epochs/lr/lambdas/condition/order/threads
  std::string kind;                     ///< "refs" | "stages"
  std::string refs_list = "1,4,10,20";  ///< refs: the reference counts (a seeded draw; smaller sets are prefixes)
  int stage_refs = 4;                   ///< stages: the reference count
  std::string test_split = "test";      ///< the split holding the subject's test sentences
  std::string sequence;                 ///< the figure's test sequence (default: the first)
  std::string out;                      ///< output folder
  bool force = false;                   ///< replace a non-empty output folder
  bool progress = true;                 ///< progress bars on stderr
  /// --shard: run only this shard's share of the sweep's jobs (ablation_jobs) into `out`, beside
  /// the other shards' outputs, and write the shard's result ablation.shard-KKKK-of-NNNN.json
  /// instead of the tables and the figure (pipeline/merge_ablation.hpp joins the shards into the
  /// tables). None = the whole sweep.
  std::optional<Shard> shard;
};

/// One job of the sweep: an id (what the shards split) and the table rows (variant keys) it gives.
struct AblationJob {
  std::string id;
  std::vector<std::string> rows;
};

/// The jobs of `ablate refs|stages`, in the order the unsharded sweep runs them: refs → one
/// adaptation per count ("refs_4" → row refs_4); stages → "stage_initial" (no adaptation: the
/// model's own style) and "stages" (one style-then-basis adaptation → rows stage_style,
/// stage_basis). 	hrow OptionError("refs") for an invalid or repeated count
std::vector<AblationJob> ablation_jobs(const std::string& kind, const std::string& refs_list);

struct AblateResult {
  std::string table_markdown;  ///< the table as written to <table_stem>.md ("" for a shard)
  std::string table_stem;      ///< "table1" | "table2"
  std::string figure;          ///< "figure1.png" | "figure2.png"
  std::string shard_file;      ///< a shard: the result written (<out>/ablation.shard-KKKK-of-NNNN.json)
  std::vector<std::string> jobs;  ///< a shard: the ids of the jobs it ran
};

/// \throw lipbench::Error naming the flag or file
AblateResult run_ablate(const AblateRequest& r);

}  // namespace lipbench::pipeline
