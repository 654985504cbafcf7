#pragma once
/// \file alignment.hpp
/// Frame alignment of a prediction with its ground truth, done before any metric (METRICS.md,
/// "Frame alignment").
///
///   // gt: 60 fps FaceFormer layout, pred: 30 fps
///   metrics::AlignedPair a = metrics::align_frames(pred, 30.0, gt, 60.0);
///   // a.gt is gt[::2] truncated to min(T_pred, ceil(T_gt / 2)) frames, a.pred likewise.
#include <cstdint>
#include <string>

#include "core/vertex_array.hpp"

namespace lipbench::metrics {

/// A prediction and its ground truth with the same frame rate and the same number of frames.
/// Both are views into the caller's arrays (no copies): keep the inputs' owners alive.
struct AlignedPair {
  VertexArray pred;             ///< T×V×3, meters, at the common frame rate
  VertexArray gt;               ///< T×V×3, meters, at the common frame rate
  int64_t gt_stride = 1;        ///< k of gt[::k] (1 when gt was not strided)
  int64_t pred_stride = 1;      ///< k of pred[::k] (1 when the prediction was not strided)
  int64_t pred_frames_in = 0;   ///< frames of the prediction before alignment
  int64_t gt_frames_in = 0;     ///< frames of the ground truth before alignment
  int64_t frames_dropped = 0;   ///< |len(strided gt) − len(strided pred)|: frames cut by truncation
  double fps = 0;               ///< the common frame rate after striding
  std::string policy;           ///< e.g. "gt[::2], truncate to shorter"
};

/// The frame counts and strides of an alignment, without the arrays (for callers that align
/// something other than two vertex arrays: adaptation features against ground truth).
struct AlignmentPlan {
  int64_t gt_stride = 1;       ///< k of gt[::k]
  int64_t pred_stride = 1;     ///< k of pred[::k]
  int64_t frames = 0;          ///< T = min(len(strided pred), len(strided gt))
  int64_t frames_dropped = 0;  ///< |len(strided gt) − len(strided pred)|
  double fps = 0;              ///< the common frame rate
  std::string stride_policy;   ///< "gt[::2]", "pred[::2]" or "same frame rate"
};

/// The plan of align_frames for T_p frames at `pred_fps` and T_g frames at `gt_fps` (same rules,
/// same errors).
AlignmentPlan plan_alignment(int64_t pred_frames, double pred_fps, int64_t gt_frames, double gt_fps);

/// The integer k ≥ 1 with |ratio − k| ≤ 1e-9, or 0 when there is none (the frame-rate ratio test
/// of every alignment).
int64_t integer_ratio(double ratio) noexcept;

/// The k of gt[::k] that brings ground truth at `gt_fps` to `pred_fps` (60 → 30: 2; 30 → 30: 1).
/// \throw InputError when gt_fps / pred_fps is not an integer ≥ 1 (or a rate is not positive)
int64_t ground_truth_stride(double pred_fps, double gt_fps);

/// Aligns `pred` and `gt` the way the field does.
/// @param pred      T_p×V×3 predicted vertices, meters, at `pred_fps`
/// @param pred_fps  frame rate of `pred` (> 0), e.g. 30
/// @param gt        T_g×V'×3 ground-truth vertices, meters, at `gt_fps` (vertex counts are not
///                  compared here; metrics::score_sequence checks them)
/// @param gt_fps    frame rate of `gt` (> 0), e.g. 60
/// @return views with equal frame counts T = min(len(strided pred), len(strided gt))
/// \note If gt_fps / pred_fps is an integer k ≥ 1 (within 1e-9) the ground truth is strided,
///       `gt[::k]` — exactly the field's `G[::2]` for 60 → 30 fps (no averaging, no interpolation).
///       Otherwise, if pred_fps / gt_fps is an integer, the prediction is strided likewise. Then
///       both are truncated to the shorter length (Imitator cuts GT to the prediction, CodeTalker
///       cuts the prediction to GT; the shorter of both covers both). Callers should warn when
///       `frames_dropped` exceeds 2.
/// \throw InputError if a frame rate is not positive and finite, or the rates are not in an
///        integer ratio ("frame rates X and Y are not in an integer ratio; resample first").
AlignedPair align_frames(const VertexArray& pred, double pred_fps, const VertexArray& gt, double gt_fps);

}  // namespace lipbench::metrics
