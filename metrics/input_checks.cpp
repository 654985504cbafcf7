#include "metrics/input_checks.hpp"

#include <string>

#include "core/error.hpp"

namespace lipbench::metrics {

void check_region(const std::vector<int32_t>& indices, int64_t vertices, const char* what) {
  if (indices.empty()) throw InputError(InputName(what), "is empty");
  for (size_t k = 0; k < indices.size(); ++k) {
    const int32_t v = indices[k];
    if (v < 0 || v >= vertices)
      throw InputError(InputName(what), "index " + std::to_string(v) + " is outside [0, " +
                               std::to_string(vertices) + ")");
    if (k > 0 && v <= indices[k - 1])
      throw InputError(InputName(what), "indices must be sorted and unique (index " +
                               std::to_string(v) + " follows " + std::to_string(indices[k - 1]) +
                               "); de-duplicate with Region::from_indices");
  }
}

void check_same_shape(const VertexArray& pred, const VertexArray& gt) {
  if (pred.frames != gt.frames || pred.vertices != gt.vertices)
    throw InputError(InputName("prediction"), "has " + std::to_string(pred.frames) + " frames x " +
                             std::to_string(pred.vertices) + " vertices but ground truth has " +
                             std::to_string(gt.frames) + " frames x " + std::to_string(gt.vertices) +
                             " vertices (align the frames first; vertex counts must match)");
  if (pred.frames == 0) throw InputError(InputName("sequence"), "no frames to score (empty after alignment)");
  if (pred.vertices <= 0) throw InputError(InputName("sequence"), "no vertices to score");
}

void check_template(const double* positions, const char* what) {
  if (positions == nullptr) throw InputError(InputName("subject template"), std::string(what) + " needs the subject's template mesh");
}

}  // namespace lipbench::metrics
