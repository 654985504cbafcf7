#include "metrics/dtw_face.hpp"

#include <cmath>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "metrics/dtw.hpp"

namespace lipbench::metrics {

double dtw_face_mm(const float* gt, int64_t gt_frames, const float* pred, int64_t pred_frames, int64_t vertices) {
  if (gt_frames <= 0 || pred_frames <= 0 || vertices <= 0)
    throw InputError(InputName("sequence"), "whole-face DTW needs frames and vertices, got " + std::to_string(gt_frames) + " and " +
                             std::to_string(pred_frames) + " frames of " + std::to_string(vertices) + " vertices");
  const auto n = static_cast<size_t>(gt_frames), m = static_cast<size_t>(pred_frames);
  const auto k = static_cast<size_t>(vertices) * 3;
  std::vector<double> cost(n * m);
  for (size_t i = 0; i < n; ++i) {
    const float* g = gt + i * k;
    for (size_t j = 0; j < m; ++j) {
      const float* p = pred + j * k;
      double s = 0;
      for (size_t c = 0; c < k; ++c) s += std::abs(static_cast<double>(g[c]) - static_cast<double>(p[c]));
      cost[i * m + j] = s * 1000.0;
    }
  }
  return dtw_cost_matrix(cost.data(), n, m) / static_cast<double>(n) / static_cast<double>(vertices);
}

}  // namespace lipbench::metrics
