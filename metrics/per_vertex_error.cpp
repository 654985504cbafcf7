#include "metrics/per_vertex_error.hpp"

#include <cmath>

#include "metrics/input_checks.hpp"

namespace lipbench::metrics {

std::vector<double> mean_vertex_error_mm(const VertexArray& pred, const VertexArray& gt) {
  check_same_shape(pred, gt);
  const int64_t V = pred.vertices;
  std::vector<double> sum(static_cast<size_t>(V), 0.0);
  for (int64_t t = 0; t < pred.frames; ++t) {
    const float* p = pred.frame(t);
    const float* g = gt.frame(t);
    for (int64_t v = 0; v < V; ++v) {
      double q = 0;
      for (int64_t c = 3 * v; c < 3 * v + 3; ++c) {
        const double d = static_cast<double>(p[c]) - static_cast<double>(g[c]);
        q += d * d;
      }
      sum[static_cast<size_t>(v)] += std::sqrt(q);
    }
  }
  const double scale = 1000.0 / static_cast<double>(pred.frames);
  for (double& s : sum) s *= scale;
  return sum;
}

}  // namespace lipbench::metrics
