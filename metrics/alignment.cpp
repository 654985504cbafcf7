#include "metrics/alignment.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/error.hpp"

namespace lipbench::metrics {

namespace {

std::string fps_text(double fps) {
  std::ostringstream s;
  s << fps;
  return s.str();
}

/// The integer k with |ratio − k| ≤ 1e-9 and k ≥ 1, or 0 when there is none.
int64_t integer_ratio(double ratio) {
  const double k = std::round(ratio);
  if (k < 1.0 || std::abs(ratio - k) > 1e-9) return 0;
  return static_cast<int64_t>(k);
}

}  // namespace

AlignedPair align_frames(const VertexArray& pred, double pred_fps, const VertexArray& gt, double gt_fps) {
  if (!(std::isfinite(pred_fps) && pred_fps > 0))
    throw InputError("", "prediction frame rate must be positive, got " + fps_text(pred_fps));
  if (!(std::isfinite(gt_fps) && gt_fps > 0))
    throw InputError("", "ground-truth frame rate must be positive, got " + fps_text(gt_fps));

  AlignedPair out;
  out.pred_frames_in = pred.frames;
  out.gt_frames_in = gt.frames;
  VertexArray p = pred, g = gt;
  std::string stride_policy;
  if (int64_t k = integer_ratio(gt_fps / pred_fps); k >= 1) {
    out.gt_stride = k;
    out.fps = pred_fps;
    if (k > 1) {
      g = gt.every(k);
      stride_policy = "gt[::" + std::to_string(k) + "]";
    } else {
      stride_policy = "same frame rate";
    }
  } else if (int64_t kp = integer_ratio(pred_fps / gt_fps); kp >= 1) {
    out.pred_stride = kp;
    out.fps = gt_fps;
    p = pred.every(kp);
    stride_policy = "pred[::" + std::to_string(kp) + "]";
  } else {
    throw InputError("", "frame rates " + fps_text(pred_fps) + " and " + fps_text(gt_fps) +
                             " are not in an integer ratio; resample first");
  }
  const int64_t n = std::min(p.frames, g.frames);
  out.frames_dropped = std::max(p.frames, g.frames) - n;
  out.pred = p.first(n);
  out.gt = g.first(n);
  out.policy = stride_policy + ", truncate to shorter";
  return out;
}

}  // namespace lipbench::metrics
