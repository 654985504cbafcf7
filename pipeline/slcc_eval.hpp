#pragma once
/// \file slcc_eval.hpp
/// `lipbench eval --metrics ...,slcc`: SLCC (metrics/slcc.hpp; docs/METRICS.md "SLCC"), the
/// speech–lip intensity correlation of Perceptual-3D-Talking-Head, over every scored prediction,
/// written as the result JSON's top-level "slcc" block.
///
///   const bool slcc = take_slcc(req.metrics);   // "lve_codetalker,slcc" -> "lve_codetalker"
///   nlohmann::json block = slcc_block(d, scored, lip_intensities, req.data);
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "io/predictions.hpp"

namespace lipbench::pipeline {

/// Removes the name "slcc" from the comma list `metrics` (spaces around names allowed); true when
/// it was there. A list of only "slcc" becomes "" (no per-sequence metric).
bool take_slcc(std::string& metrics);

/// The "slcc" block: one row per scored file, `lip[i]` the lip intensity of `scored[i]` as loaded
/// (metrics::slcc_lip_intensity of the whole prediction at its own rate, as the script reads the
/// file), its sequence's audio from `d`.
/// \throw as check_slcc_inputs
nlohmann::json slcc_block(const Dataset& d, const std::vector<io::PredictionFile>& scored, const std::vector<double>& lip,
                          const std::string& data);

/// Refuses SLCC before any scoring when the data cannot give it: a mesh smaller than the mouth map,
/// a scored sequence without audio (naming its file), a name with a level or code outside the tables.
void check_slcc_inputs(const Dataset& d, const std::vector<io::PredictionFile>& scored, const std::string& data);

}  // namespace lipbench::pipeline
