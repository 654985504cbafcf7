#pragma once
/// \file sample_metrics.hpp
/// The metrics over the several predictions of each sequence (`--sample-metrics`; docs/METRICS.md
/// "Metrics over several predictions of a sequence"): FaceDiffuser's and ProbTalk3D's diversity,
/// ProbTalk3D's MEE and CE, over the groups of scored files (the conditions of a sequence, or the
/// `_sample_<k>` files of one (sequence, condition)), as the result JSON's "sample_metrics" block.
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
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

/// What one group of predictions gave, for the aggregates: FaceDiffuser's and ProbTalk3D's diversity
/// (absent when not computed for the group), ProbTalk3D's MEE and CE as sums over its T frames.
struct SampleGroupSums {
  std::optional<double> diversity;             ///< diversity_facediffuser, metres
  std::optional<double> diversity_probtalk3d;  ///< metres
  double mee_sum = 0, ce_sum = 0;              ///< m², summed over the group's frames
  int64_t frames = 0;                          ///< T of MEE/CE (0 without them)
};

/// The groups of the sample metrics before aggregation: each group's entry of the block's
/// "sequences" and its sums, by group key (sorted, as the aggregates add them up).
struct SampleGroups {
  nlohmann::json per = nlohmann::json::object();
  std::map<std::string, SampleGroupSums> sums;
};

/// The groups of `scored` (sample_group_key), each prediction as the engine aligned it (`kept[i]`
/// for `scored[i]`), a group cut to its shortest; `sample_lips` for MEE and CE; `protocol` (may be
/// null) for FaceDiffuser's prediction-only diversity. With `only_ids`, only the groups of those
/// ids are computed (`kept` may be empty elsewhere); ProbTalk3D's shuffle still draws the others'
/// orders, so a shard's groups get the orders of the unsharded run.
SampleGroups sample_metric_groups(const std::vector<std::string>& sample_names, const std::vector<io::PredictionFile>& scored,
                                  const std::vector<ScoredPrediction>& kept, bool by_sample, int64_t V,
                                  const std::optional<Region>& sample_lips, const ProtocolPreset* protocol,
                                  const std::set<std::string>* only_ids = nullptr);

/// The "sample_metrics" block of `groups`: each metric aggregated over the groups in key order
/// (the mean of the diversities, MEE and CE pooled over the frames); `sample_lips_region` is
/// reports::region_json of the MEE/CE region (null without them).
nlohmann::json sample_metrics_block(const std::vector<std::string>& sample_names, const SampleGroups& groups, bool by_sample,
                                    const nlohmann::json& sample_lips_region, const ProtocolPreset* protocol);

/// The result JSON's "sample_metrics" block for `sample_names`: the groups of `scored` (sample_group_key),
/// each prediction as the engine aligned it (`kept[i]` for `scored[i]`), a group cut to its shortest;
/// `sample_lips` for MEE and CE; `protocol` (may be null) for FaceDiffuser's prediction-only diversity.
nlohmann::json sample_metrics_json(const std::vector<std::string>& sample_names, const std::vector<io::PredictionFile>& scored,
                                   const std::vector<ScoredPrediction>& kept, bool by_sample, int64_t V,
                                   const std::optional<Region>& sample_lips, const ProtocolPreset* protocol);

}  // namespace lipbench::pipeline
