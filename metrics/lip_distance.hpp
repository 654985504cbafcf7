#pragma once
/// \file lip_distance.hpp
/// The lip distance curve d_t (mm) used by Lip-Sync and the lip-distance plots: the distance
/// between an upper-lip point and a lower-lip point in every frame.
///
///   std::vector<double> d = metrics::lip_distance_mm(gt, LipPair{3533, 3509});   // FLAME default
///   // or, with FLAME's flame_static_embedding.pkl and the mesh faces:
///   auto lmk = metrics::landmarks_from_embedding(faces, lmk_face_idx, lmk_b_coords);
///   auto [up, lo] = metrics::imitator_lip_landmarks(lmk);                       // landmarks 45/49
///   std::vector<double> d2 = metrics::lip_distance_mm(gt, up, lo);
#include <array>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/vertex_array.hpp"

namespace lipbench::metrics {

/// FLAME vertices that dominate Imitator's barycentric landmarks 45 and 49 (METRICS.md); the
/// default lip pair when V = 5023 and nothing else is given.
inline constexpr int32_t kFlameUpperLipVertex = 3533;
inline constexpr int32_t kFlameLowerLipVertex = 3509;

/// Imitator's landmark indices for the inner upper-lip and inner lower-lip midpoints.
/// \note 0-based indices into the rows of FLAME's `flame_static_embedding.pkl` (`lmk_face_idx`,
///       51 landmarks = the 68-point iBUG layout without the 17 jaw-contour points). Imitator's
///       released code indexes the landmark tensor as `face_keypoints[:, 45]` and `[:, 49]` in
///       Python, i.e. 0-based; 45 ↔ iBUG point 63 (1-based, inner upper lip centre) and
///       49 ↔ iBUG point 67 (inner lower lip centre).
inline constexpr int kImitatorUpperLipLandmark = 45;
inline constexpr int kImitatorLowerLipLandmark = 49;

/// A point on the mesh surface: Σ_k bary[k] · x[vertices[k]].
struct Landmark {
  std::array<int32_t, 3> vertices{};  ///< the triangle's vertex indices
  std::array<double, 3> bary{};       ///< barycentric weights (usually summing to 1)
};

/// Lip distance per frame between two vertices.
/// @param x  T×V×3 vertices, meters, any frame rate
/// @param p  upper and lower lip vertex indices in [0, V)
/// @return T values d_t = ‖x_t,upper − x_t,lower‖ · 1000, millimeters, at x's frame rate
/// \throw InputError if an index is outside [0, V)
std::vector<double> lip_distance_mm(const VertexArray& x, LipPair p);

/// Lip distance per frame between two barycentric landmarks.
/// @param x      T×V×3 vertices, meters
/// @param upper  upper-lip landmark; its vertex indices must be in [0, V)
/// @param lower  lower-lip landmark
/// @return T values ‖l_t,upper − l_t,lower‖ · 1000, millimeters
/// \throw InputError if a landmark's vertex index is outside [0, V)
std::vector<double> lip_distance_mm(const VertexArray& x, const Landmark& upper, const Landmark& lower);

/// Builds landmarks from FLAME's static landmark embedding.
/// @param faces         F triangles (vertex indices ≥ 0)
/// @param lmk_face_idx  L face indices in [0, F), one per landmark (`lmk_face_idx`)
/// @param lmk_b_coords  L×3 barycentric coordinates, row-major (`lmk_b_coords`), finite
/// @return L landmarks, in embedding order (0-based)
/// \throw InputError naming the first bad landmark when a face index is out of range, the
///        coordinate count is not 3·L, a coordinate is not finite or a face has a negative index
std::vector<Landmark> landmarks_from_embedding(const std::vector<std::array<int32_t, 3>>& faces,
                                               const std::vector<int64_t>& lmk_face_idx,
                                               const std::vector<double>& lmk_b_coords);

/// Picks the (upper, lower) lip landmarks; defaults are Imitator's 45 and 49 (0-based).
/// \throw InputError if an index is outside [0, landmarks.size())
std::pair<Landmark, Landmark> imitator_lip_landmarks(const std::vector<Landmark>& landmarks,
                                                     int upper = kImitatorUpperLipLandmark,
                                                     int lower = kImitatorLowerLipLandmark);

/// Checks a landmark's vertex indices against V. \throw InputError naming `what`.
void check_landmark(const Landmark& l, int64_t vertices, const char* what);

/// Position of landmark `l` in one frame.
/// @param frame  V×3 row-major vertices, meters (indices already checked)
/// @return the landmark position in meters, computed in double
inline std::array<double, 3> landmark_position(const float* frame, const Landmark& l) noexcept {
  std::array<double, 3> out{0.0, 0.0, 0.0};
  for (int k = 0; k < 3; ++k) {
    const float* v = frame + 3 * static_cast<int64_t>(l.vertices[k]);
    for (int c = 0; c < 3; ++c) out[c] += l.bary[k] * static_cast<double>(v[c]);
  }
  return out;
}

/// Lip distance of one frame between two vertices (the kernel of lip_distance_mm).
/// @param frame  V×3 row-major vertices, meters (indices already checked)
/// @return ‖x_upper − x_lower‖ · 1000 in millimeters, computed in double
inline double frame_lip_distance_mm(const float* frame, LipPair p) noexcept {
  const float* u = frame + 3 * static_cast<int64_t>(p.upper);
  const float* l = frame + 3 * static_cast<int64_t>(p.lower);
  const double dx = double(u[0]) - double(l[0]), dy = double(u[1]) - double(l[1]), dz = double(u[2]) - double(l[2]);
  return std::sqrt(dx * dx + dy * dy + dz * dz) * 1000.0;
}

/// Lip distance of one frame between two barycentric landmarks (indices already checked), mm.
inline double frame_lip_distance_mm(const float* frame, const Landmark& upper, const Landmark& lower) noexcept {
  const std::array<double, 3> u = landmark_position(frame, upper), l = landmark_position(frame, lower);
  const double dx = u[0] - l[0], dy = u[1] - l[1], dz = u[2] - l[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz) * 1000.0;
}

}  // namespace lipbench::metrics
