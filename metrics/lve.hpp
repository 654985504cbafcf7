#pragma once
/// \file lve.hpp
/// Lip vertex errors of the CodeTalker and MeshTalk dialects (unscaled meters; METRICS.md).
///
///   std::vector<metrics::LveSums> per_seq;                       // one per test sequence
///   per_seq.push_back(metrics::lve_codetalker(a.pred, a.gt, lips.indices));
///   double lve = metrics::lve_codetalker_pooled(per_seq);        // m², pooled over all frames
///   double mt  = metrics::lve_meshtalk_m(a.pred, a.gt, lips.indices);   // m, one sequence
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/vertex_array.hpp"

namespace lipbench::metrics {

/// Per-sequence sums for CodeTalker's lip vertex error, which is pooled over all frames.
struct LveSums {
  double sum_m2 = 0;   ///< Σ_t max over v∈L of ‖P_tv − G_tv‖², m²
  int64_t frames = 0;  ///< T
  /// The sequence's own mean (m²); 0 for zero frames.
  double mean() const noexcept { return frames == 0 ? 0.0 : sum_m2 / static_cast<double>(frames); }
};

/// `lve_codetalker` sums of one sequence.
/// @param pred, gt  T×V×3 aligned vertices, meters, same frame rate
/// @param lips      lip set L: sorted, unique, in [0, V) (CodeTalker's `lve.txt`, de-duplicated)
/// \note Per frame: max over v∈L of the **squared** distance ‖P−G‖², no unit scaling: the unit
///       is m², although CodeTalker/FaceDiffuser tables print "×10⁻⁵ mm".
/// \throw InputError on shape mismatch, zero frames or a bad lip set
LveSums lve_codetalker(const VertexArray& pred, const VertexArray& gt, const std::vector<int32_t>& lips);

/// CodeTalker's aggregation: Σ sum_m2 / Σ frames over all sequences (every frame weighs the
/// same, so long sequences weigh more than in a mean over sequences), m².
/// \throw InputError if there are no frames at all
double lve_codetalker_pooled(const std::vector<LveSums>& sequences);

/// MeshTalk's per-frame kernel: centre the frame's lip vertices on their own mean (P and G
/// separately), return max over v∈L of ‖(P_v − mean_L P) − (G_v − mean_L G)‖, meters.
/// @param p, g          V×3 row-major frames, float meters
/// @param lips, n_lips  L, in [0, V) (checked by the caller), n_lips > 0
inline double meshtalk_frame_max(const float* p, const float* g, const int32_t* lips, size_t n_lips) noexcept {
  double pm[3] = {0, 0, 0}, gm[3] = {0, 0, 0};
  for (size_t k = 0; k < n_lips; ++k)
    for (int c = 0; c < 3; ++c) {
      pm[c] += static_cast<double>(p[3 * static_cast<int64_t>(lips[k]) + c]);
      gm[c] += static_cast<double>(g[3 * static_cast<int64_t>(lips[k]) + c]);
    }
  const auto n = static_cast<double>(n_lips);
  for (int c = 0; c < 3; ++c) {
    pm[c] /= n;
    gm[c] /= n;
  }
  double max_sq = 0;
  for (size_t k = 0; k < n_lips; ++k) {
    double q = 0;
    for (int c = 0; c < 3; ++c) {
      const double d = (static_cast<double>(p[3 * static_cast<int64_t>(lips[k]) + c]) - pm[c]) -
                       (static_cast<double>(g[3 * static_cast<int64_t>(lips[k]) + c]) - gm[c]);
      q += d * d;
    }
    if (q > max_sq) max_sq = q;
  }
  return std::sqrt(max_sq);
}

/// `lve_meshtalk` of one sequence: mean over t of meshtalk_frame_max, meters.
/// @param pred, gt  T×V×3 aligned vertices, meters;  @param lips  L, sorted, unique, in [0, V)
/// \note Aggregated over sequences with a plain mean (metrics::aggregate).
/// \throw InputError on shape mismatch, zero frames or a bad lip set
double lve_meshtalk_m(const VertexArray& pred, const VertexArray& gt, const std::vector<int32_t>& lips);

}  // namespace lipbench::metrics
