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


void check_rates(double pred_fps, double gt_fps) {
  if (!(std::isfinite(pred_fps) && pred_fps > 0))
    throw InputError(InputName("frame rates"), "the prediction's rate must be positive, got " + fps_text(pred_fps));
  if (!(std::isfinite(gt_fps) && gt_fps > 0))
    throw InputError(InputName("frame rates"), "the ground truth's rate must be positive, got " + fps_text(gt_fps));
}

}  // namespace

int64_t integer_ratio(double ratio) noexcept {
  const double k = std::round(ratio);
  if (!(k >= 1.0) || std::abs(ratio - k) > 1e-9) return 0;
  return static_cast<int64_t>(k);
}

AlignmentPlan plan_alignment(int64_t pred_frames, double pred_fps, int64_t gt_frames, double gt_fps) {
  check_rates(pred_fps, gt_fps);
  AlignmentPlan out;
  int64_t p = pred_frames, g = gt_frames;
  if (int64_t k = integer_ratio(gt_fps / pred_fps); k >= 1) {
    out.gt_stride = k;
    out.fps = pred_fps;
    if (k > 1) {
      g = (gt_frames + k - 1) / k;
      out.stride_policy = "gt[::" + std::to_string(k) + "]";
    } else {
      out.stride_policy = "same frame rate";
    }
  } else if (int64_t kp = integer_ratio(pred_fps / gt_fps); kp >= 1) {
    out.pred_stride = kp;
    out.fps = gt_fps;
    p = (pred_frames + kp - 1) / kp;
    out.stride_policy = "pred[::" + std::to_string(kp) + "]";
  } else {
    throw InputError(InputName("frame rates"), fps_text(pred_fps) + " and " + fps_text(gt_fps) +
                                                   " are not in an integer ratio; resample first");
  }
  out.frames = std::min(p, g);
  out.frames_dropped = std::max(p, g) - out.frames;
  return out;
}

int64_t ground_truth_stride(double pred_fps, double gt_fps) {
  check_rates(pred_fps, gt_fps);
  const int64_t k = integer_ratio(gt_fps / pred_fps);
  if (k < 1)
    throw InputError(InputName("frame rates"), "ground truth at " + fps_text(gt_fps) + " fps cannot be strided to " + fps_text(pred_fps) +
                             " fps (not an integer multiple)");
  return k;
}

AlignedPair align_frames(const VertexArray& pred, double pred_fps, const VertexArray& gt, double gt_fps) {
  const AlignmentPlan plan = plan_alignment(pred.frames, pred_fps, gt.frames, gt_fps);
  AlignedPair out;
  out.pred_frames_in = pred.frames;
  out.gt_frames_in = gt.frames;
  out.gt_stride = plan.gt_stride;
  out.pred_stride = plan.pred_stride;
  out.fps = plan.fps;
  const VertexArray p = plan.pred_stride > 1 ? pred.every(plan.pred_stride) : pred;
  const VertexArray g = plan.gt_stride > 1 ? gt.every(plan.gt_stride) : gt;
  out.frames_dropped = plan.frames_dropped;
  out.pred = p.first(plan.frames);
  out.gt = g.first(plan.frames);
  out.policy = plan.stride_policy + ", truncate to shorter";
  return out;
}

}  // namespace lipbench::metrics
