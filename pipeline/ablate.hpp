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
#include <string>

#include "pipeline/adapt.hpp"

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
};

struct AblateResult {
  std::string table_markdown;  ///< the table as written to <table_stem>.md
  std::string table_stem;      ///< "table1" | "table2"
  std::string figure;          ///< "figure1.png" | "figure2.png"
};

/// \throw lipbench::Error naming the flag or file
AblateResult run_ablate(const AblateRequest& r);

}  // namespace lipbench::pipeline
