#pragma once
/// \file sample_metrics.hpp
/// The metrics over the several predictions of each sequence (`--sample-metrics`; docs/METRICS.md
/// "Metrics over several predictions of a sequence"): FaceDiffuser's and ProbTalk3D's diversity,
/// ProbTalk3D's MEE and CE, over the groups of scored files (the conditions of a sequence, or the
/// `_sample_<k>` files of one (sequence, condition)), as the result JSON's "sample_metrics" block.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/vertex_array.hpp"
#include "io/predictions.hpp"
#include "metrics/alignment.hpp"
#include "pipeline/protocols.hpp"

namespace lipbench::pipeline {

/// The group of a prediction for the sample metrics: without samples a sequence's predictions are
/// its conditions (key: the id); with samples, the samples of one (sequence, condition) (key: the
/// file name without the sample part).
std::string sample_group_key(const io::PredictionFile& f, bool by_sample);

/// ProbTalk3D's evaluation.py splits 10 samples of a sequence into two halves of 5: every group of
/// `scored` must hold 10. \throw OptionError("sample_metrics", ...) naming the group that does not
void check_probtalk3d_groups(const std::vector<io::PredictionFile>& scored, bool by_sample);

/// A scored prediction as the scoring engine read it (metrics::PredictionSource::scored): the
/// vertices as loaded (T_p×V×3 metres, converted and checked, at the file's rate) and their
/// alignment with the ground truth, so the sample metrics neither load nor align it again.
struct ScoredPrediction {
  VertexArray vertices;
  metrics::AlignedPair aligned;
};

/// The result JSON's "sample_metrics" block for `sample_names`: the groups of `scored` (sample_group_key),
/// each prediction as the engine aligned it (`kept[i]` for `scored[i]`), a group cut to its shortest;
/// `sample_lips` for MEE and CE; `protocol` (may be null) for FaceDiffuser's prediction-only diversity.
nlohmann::json sample_metrics_json(const std::vector<std::string>& sample_names, const std::vector<io::PredictionFile>& scored,
                                   const std::vector<ScoredPrediction>& kept, bool by_sample, int64_t V,
                                   const std::optional<Region>& sample_lips, const ProtocolPreset* protocol);

}  // namespace lipbench::pipeline
