#pragma once
/// \file plot.hpp
/// Data preparation for the plots (`lipbench plot`, and `lipbench report` when it draws them):
/// lip distance curves and per-vertex error maps computed with the metrics library from the
/// same inputs and options as `eval`.
#include <string>
#include <vector>

#include "cli/eval.hpp"
#include "core/dataset.hpp"
#include "reports/heatmap.hpp"
#include "reports/plot.hpp"

namespace lipbench::cli {

/// Lip distance curves of `sequence` for every prediction folder/store in `preds` (aligned with
/// metrics::align_frames, distances from metrics::lip_distance_mm with the lip source of
/// resolve_lip_source). The ground truth curve is the longest aligned one; `dtw` adds the DTW
/// path between the ground truth and the first prediction (metrics::dtw_path).
/// @param names  legend names, one per prediction (empty = the folders' names)
/// \throw InputError naming the flag or file (unknown sequence, no prediction for it, ...)
reports::LipDistanceCurves lip_distance_curves(const EvalArgs& a, const Dataset& d, const std::vector<std::string>& preds,
                                               const std::vector<std::string>& names, const std::string& sequence,
                                               bool dtw);

/// Per-vertex mean L2 error (mm) of `pred` against the ground truth over all frames of the
/// subject's predicted sequences (or of `sequence` only), on the subject's template mesh.
/// \throw InputError when the subject has no template, there are no faces, or no predictions
reports::Heatmap error_heatmap(const EvalArgs& a, const Dataset& d, const std::string& pred, const std::string& subject,
                               const std::string& sequence);

/// The name used for a prediction folder or store in legends and tables.
std::string prediction_name(const std::string& pred);

/// Comma list → items (empty items dropped).
std::vector<std::string> split_commas(const std::string& s);

}  // namespace lipbench::cli
