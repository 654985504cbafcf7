#pragma once
/// \file dtw_align.hpp
/// Multi-dimensional DTW with its path, for the `retrieval` baseline (metrics/dtw.hpp is the
/// scalar one of the Lip-Sync metric).
///
///   DtwAlignment a = dtw_align(test_feats, train_feats);   // rows are frames
///   for (auto [i, j] : a.path) ...                           // i: row of a, j: row of b
#include <cstdint>
#include <utility>
#include <vector>

#include "baselines/features.hpp"

namespace lipbench::baselines {

struct DtwAlignment {
  double cost = 0;  ///< accumulated cost D[n, m]
  std::vector<std::pair<int64_t, int64_t>> path;  ///< from (0, 0) to (n−1, m−1), monotone
};

/// Largest n·m accepted (cells of the cost matrix, 8 bytes each).
inline constexpr int64_t kMaxDtwCells = 64LL << 20;

/// @param a  n×d, @param b  m×d (same d), rows are frames
/// \note cost(i, j) = ‖a_i − b_j‖₂ (double); D[0,0] = cost(0,0), D[i,j] = cost(i,j) +
///       min(D[i−1,j−1], D[i−1,j], D[i,j−1]), every step weight 1, no window. The traceback from
///       (n−1, m−1) prefers diagonal, then (i−1, j), then (i, j−1) on ties.
/// \throw InputError if n or m is 0, d differs, n·m > kMaxDtwCells, or a value is not finite
DtwAlignment dtw_align(const FeatureMatrix& a, const FeatureMatrix& b);
/// Same cost without the path, in O(m) memory.
double dtw_align_cost(const FeatureMatrix& a, const FeatureMatrix& b);

}  // namespace lipbench::baselines
