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

#include "core/dataset.hpp"
#include "io/predictions.hpp"
#include "pipeline/eval_request.hpp"
#include "pipeline/prediction_checks.hpp"
#include "pipeline/protocols.hpp"

namespace lipbench::pipeline {

/// The group of a prediction for the sample metrics: without samples a sequence's predictions are
/// its conditions (key: the id); with samples, the samples of one (sequence, condition) (key: the
/// file name without the sample part).
std::string sample_group_key(const io::PredictionFile& f, bool by_sample);

/// ProbTalk3D's evaluation.py splits 10 samples of a sequence into two halves of 5: every group of
/// `scored` must hold 10. \throw InputError("--sample-metrics", ...) naming the group that does not
void check_probtalk3d_groups(const std::vector<io::PredictionFile>& scored, bool by_sample);

/// The result JSON's "sample_metrics" block for `sample_names`: each group of `scored`, aligned as
/// eval aligns it and cut to the group's shortest; `sample_lips` for MEE and CE; `protocol` (may be
/// null) for FaceDiffuser's prediction-only diversity.
nlohmann::json sample_metrics_json(const std::vector<std::string>& sample_names, const std::vector<io::PredictionFile>& scored,
                                   bool by_sample, const io::PredictionSet& ps, const Dataset& d,
                                   const PredictionConventions& conventions, const EvalRequest& a, int64_t V,
                                   const std::optional<Region>& sample_lips, const ProtocolPreset* protocol);

}  // namespace lipbench::pipeline
