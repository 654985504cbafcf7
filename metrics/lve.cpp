#include "metrics/lve.hpp"

#include "core/error.hpp"
#include "metrics/input_checks.hpp"
#include "metrics/vertex_error.hpp"

namespace lipbench::metrics {

LveSums lve_codetalker(const VertexArray& pred, const VertexArray& gt, const std::vector<int32_t>& lips) {
  check_same_shape(pred, gt);
  check_region(lips, pred.vertices, "lip region");
  LveSums s;
  for (int64_t t = 0; t < pred.frames; ++t)
    s.sum_m2 += frame_error_stats(pred.frame(t), gt.frame(t), pred.vertices, lips.data(), lips.size(), false, nullptr)
                    .lip_max_sq;
  s.frames = pred.frames;
  return s;
}

double lve_codetalker_pooled(const std::vector<LveSums>& sequences) {
  double sum = 0;
  int64_t frames = 0;
  for (const LveSums& s : sequences) {
    sum += s.sum_m2;
    frames += s.frames;
  }
  if (frames == 0) throw InputError(InputName("sequences"), "lve_codetalker: no frames to pool");
  return sum / static_cast<double>(frames);
}

double lve_meshtalk_m(const VertexArray& pred, const VertexArray& gt, const std::vector<int32_t>& lips) {
  check_same_shape(pred, gt);
  check_region(lips, pred.vertices, "lip region");
  double sum = 0;
  for (int64_t t = 0; t < pred.frames; ++t) sum += meshtalk_frame_max(pred.frame(t), gt.frame(t), lips.data(), lips.size());
  return sum / static_cast<double>(pred.frames);
}

}  // namespace lipbench::metrics
