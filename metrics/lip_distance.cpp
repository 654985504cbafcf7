#include "metrics/lip_distance.hpp"

#include <cmath>
#include <string>

#include "core/error.hpp"

namespace lipbench::metrics {


void check_landmark(const Landmark& l, int64_t vertices, const char* what) {
  for (int32_t v : l.vertices)
    if (v < 0 || v >= vertices)
      throw InputError(InputName(what), "uses vertex " + std::to_string(v) + ", outside [0, " +
                               std::to_string(vertices) + ")");
}

std::vector<double> lip_distance_mm(const VertexArray& x, LipPair p) {
  for (auto [name, v] : {std::pair{"upper", p.upper}, std::pair{"lower", p.lower}})
    if (v < 0 || v >= x.vertices)
      throw InputError(InputName("lip pair"), std::string(name) + " vertex " + std::to_string(v) +
                               " is outside [0, " + std::to_string(x.vertices) + ")");
  std::vector<double> d(static_cast<size_t>(x.frames));
  for (int64_t t = 0; t < x.frames; ++t) {
    d[static_cast<size_t>(t)] = frame_lip_distance_mm(x.frame(t), p);
  }
  return d;
}

std::vector<double> lip_distance_mm(const VertexArray& x, const Landmark& upper, const Landmark& lower) {
  check_landmark(upper, x.vertices, "upper lip landmark");
  check_landmark(lower, x.vertices, "lower lip landmark");
  std::vector<double> d(static_cast<size_t>(x.frames));
  for (int64_t t = 0; t < x.frames; ++t)
    d[static_cast<size_t>(t)] = frame_lip_distance_mm(x.frame(t), upper, lower);
  return d;
}

std::vector<Landmark> landmarks_from_embedding(const std::vector<std::array<int32_t, 3>>& faces,
                                               const std::vector<int64_t>& lmk_face_idx,
                                               const std::vector<double>& lmk_b_coords) {
  if (lmk_b_coords.size() != 3 * lmk_face_idx.size())
    throw InputError(InputName("landmark embedding"), "has " + std::to_string(lmk_face_idx.size()) +
                             " face indices but " + std::to_string(lmk_b_coords.size()) +
                             " barycentric coordinates (expected " +
                             std::to_string(3 * lmk_face_idx.size()) + ")");
  std::vector<Landmark> out(lmk_face_idx.size());
  const auto F = static_cast<int64_t>(faces.size());
  for (size_t i = 0; i < lmk_face_idx.size(); ++i) {
    const int64_t f = lmk_face_idx[i];
    const std::string which = "landmark " + std::to_string(i);
    if (f < 0 || f >= F)
      throw InputError(InputName("landmark embedding"), which + ": face index " + std::to_string(f) + " is outside [0, " +
                               std::to_string(F) + ")");
    for (int k = 0; k < 3; ++k) {
      const int32_t v = faces[static_cast<size_t>(f)][static_cast<size_t>(k)];
      if (v < 0) throw InputError(InputName("landmark embedding"), which + ": face " + std::to_string(f) + " has negative vertex " + std::to_string(v));
      const double b = lmk_b_coords[3 * i + static_cast<size_t>(k)];
      if (!std::isfinite(b)) throw InputError(InputName("landmark embedding"), which + ": barycentric coordinate is not finite");
      out[i].vertices[static_cast<size_t>(k)] = v;
      out[i].bary[static_cast<size_t>(k)] = b;
    }
  }
  return out;
}

std::pair<Landmark, Landmark> imitator_lip_landmarks(const std::vector<Landmark>& landmarks, int upper, int lower) {
  const auto n = static_cast<int64_t>(landmarks.size());
  for (int i : {upper, lower})
    if (i < 0 || i >= n)
      throw InputError(InputName("lip landmarks"), "landmark " + std::to_string(i) + " is outside [0, " + std::to_string(n) +
                               ") of the landmark embedding");
  return {landmarks[static_cast<size_t>(upper)], landmarks[static_cast<size_t>(lower)]};
}

}  // namespace lipbench::metrics
