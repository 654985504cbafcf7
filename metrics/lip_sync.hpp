#pragma once
/// \file lip_sync.hpp
/// `lip_sync` (3DiFACE / Imitator): DTW between the ground-truth and predicted lip distance
/// curves, divided by the ground-truth length.
///
///   double ls = metrics::lip_sync_mm(a.pred, a.gt, LipPair{3533, 3509});          // (pred, gt) as every metric
///   // or from curves (ground truth first, as the DTW is normalised by its length):
///   double lc = metrics::lip_sync_curves_mm(lip_distance_mm(a.gt, pair), lip_distance_mm(a.pred, pair));
#include <vector>

#include "core/dataset_model.hpp"
#include "core/vertex_array.hpp"
#include "metrics/lip_distance.hpp"

namespace lipbench::metrics {

/// Lip-Sync from two lip distance curves. Named apart from the vertex overloads below, which take
/// (pred, gt) like every other metric: the metric is asymmetric (divided by T_G), and the curves
/// come ground truth first.
/// @param d_gt    T_G ground-truth lip distances, mm (metrics::lip_distance_mm)
/// @param d_pred  T_P predicted lip distances, mm, same frame rate
/// @return DTW_L1(d_gt, d_pred) / T_G, mm (accumulated DTW cost, metrics::dtw_cost, divided by
///         the length of the ground-truth curve)
/// \throw InputError if a curve is empty or not finite
double lip_sync_curves_mm(const std::vector<double>& d_gt, const std::vector<double>& d_pred);

/// Lip-Sync of one aligned sequence with a vertex lip pair.
/// @param pred, gt  T×V×3 aligned vertices, meters, same frame rate
/// @param pair      (upper, lower) lip vertices; FLAME default 3533/3509
/// \throw InputError on shape mismatch, zero frames or a pair outside [0, V)
double lip_sync_mm(const VertexArray& pred, const VertexArray& gt, LipPair pair);

/// Lip-Sync of one aligned sequence with barycentric landmarks (Imitator's 45/49).
/// \throw InputError on shape mismatch, zero frames or a landmark vertex outside [0, V)
double lip_sync_mm(const VertexArray& pred, const VertexArray& gt, const Landmark& upper, const Landmark& lower);

}  // namespace lipbench::metrics
