#pragma once
/// \file sequence_scorer.hpp
/// The sequence scorer behind `lipbench eval`: every requested metric of one aligned sequence in a
/// single pass over its frames, then aggregation over sequences exactly as each dialect does it.
///
///   metrics::ScoreSettings s;
///   s.metrics = metrics::parse_metric_list("all");
///   s.lips = &regions.at("lips").indices;              // sorted, unique
///   s.upper_face = &upper.indices;                     // forehead ∪ eye_region
///   s.lip_pair = LipPair{3533, 3509};
///   s.template_positions = tmpl.positions_f64.data();  // V×3 double, needed by FDD
///   std::vector<metrics::SequenceScore> scores;
///   for (auto& [id, seq] : sequences) {
///     metrics::AlignedPair a = metrics::align_frames(pred, 30, seq.vertices, 60);
///     scores.push_back(metrics::score_sequence(a.pred, a.gt, s));
///   }
///   std::map<std::string, double> table = metrics::aggregate(scores, s.metrics);
///
/// Metric names, units and definitions: metric_table() (metrics/registry.hpp) and docs/METRICS.md.
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/vertex_array.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/registry.hpp"

namespace lipbench::metrics {

/// Inputs shared by all sequences of an evaluation. Pointers are borrowed, not owned.
struct ScoreSettings {
  std::vector<std::string> metrics;                ///< names from metric_table()
  const std::vector<int32_t>* lips = nullptr;      ///< L: sorted, unique, in [0, V); lip metrics
  const std::vector<int32_t>* upper_face = nullptr;  ///< U: sorted, unique, in [0, V); FDD
  std::optional<LipPair> lip_pair;                 ///< lip_sync / lip distance curves
  /// (upper, lower) barycentric landmarks; when set they are used instead of `lip_pair`.
  std::optional<std::pair<Landmark, Landmark>> lip_landmarks;
  const double* template_positions = nullptr;      ///< V×3, meters, the subject's template in double; FDD
  bool keep_curves = false;                        ///< fill the per-frame curves of SequenceScore
};

/// Scores of one sequence.
struct SequenceScore {
  std::map<std::string, double> values;  ///< metric name → per-sequence value (unit of metric_info)
  /// Pooled dialects (Aggregation::kPooledFrames): name → the sum and frame count they pool,
  /// e.g. "lve_codetalker" → (Σ_t max_{v∈L} ‖P−G‖², m²; T).
  std::map<std::string, std::pair<double, int64_t>> pooled;
  // Per-frame curves (when keep_curves), T values each, at the aligned frame rate:
  std::vector<double> lip_distance_gt;    ///< mm; when a lip pair or landmarks are set
  std::vector<double> lip_distance_pred;  ///< mm; when a lip pair or landmarks are set
  std::vector<double> lip_max_per_frame;  ///< max_{v∈L} ‖P−G‖·1000, mm; when `lips` is set
};

/// Scores one aligned sequence in one pass over its frames.
/// @param pred, gt  T×V×3 aligned vertices (metrics::align_frames), meters, same frame rate
/// @param s         which metrics, and the regions / lip pair / template they need
/// \note Each frame is read once; every vertex's ‖P−G‖ is computed once (double precision from
///       the float data) and feeds every distance metric. No threads, no per-frame allocations:
///       the result is bit-identical for identical inputs. Values equal the standalone functions
///       (vertex_errors, lve_codetalker, lve_meshtalk_m, fdd, velocity_error_mm, lip_sync_mm).
/// \throw InputError if T or V differ, T = 0, a metric is unknown, or a requested metric lacks
///        its input (lip region, upper-face region, template, lip pair; velocity_error: T ≥ 2),
///        or a region / lip pair / landmark index is invalid for V
SequenceScore score_sequence(const VertexArray& pred, const VertexArray& gt, const ScoreSettings& s);

/// The frame loop of score_sequence, fed one aligned frame at a time (e.g. from small read
/// buffers, so that a sequence is never held whole):
///
///   SequenceScorer sc(T, V, s);                       // checks settings as score_sequence does
///   for (int64_t t = 0; t < T; ++t) sc.add_frame(pred_t, gt_t);
///   SequenceScore r = sc.finish();
///
/// Same operations in the same order as score_sequence: the result is bit-identical.
class SequenceScorer {
 public:
  /// \throw InputError as score_sequence for T ≤ 0, V ≤ 0 and bad settings
  SequenceScorer(int64_t frames, int64_t vertices, const ScoreSettings& s);
  ~SequenceScorer();
  SequenceScorer(SequenceScorer&&) noexcept;
  SequenceScorer& operator=(SequenceScorer&&) noexcept;
  /// Adds aligned frame number frames_added(): `pred`, `gt` are V×3 row-major floats, meters.
  /// @return true when the frame's all-vertex error was computed and is finite, which proves that
  ///         every coordinate of both frames is finite (a NaN or ±Inf in either makes a difference
  ///         non-finite; float differences taken in double cannot overflow), so the caller need not
  ///         scan them; false says nothing (the metrics asked for may not read every vertex).
  /// \throw std::logic_error past `frames` frames
  bool add_frame(const float* pred, const float* gt);
  int64_t frames() const noexcept;
  int64_t frames_added() const noexcept;

  /// A sequence held whole in memory, scored on several threads with bit-identical results:
  ///
  ///   SequenceScorer sc(T, V, s);
  ///   SequenceScorer::Frames f{pred.data, pred.frame_stride, gt.data, gt.frame_stride};
  ///   sc.begin_frames();                                 // per-frame slots for all T frames
  ///   // on any threads, for disjoint ranges [t0, t1) covering [0, T):
  ///   std::vector<int64_t> unchecked = sc.compute_frames(f, t0, t1);
  ///   sc.commit_frames(f);                               // the reduction, in frame order
  ///
  /// compute_frames does each frame's per-vertex work (the same kernels as add_frame) into that
  /// frame's slot; commit_frames adds the slots up in frame order (and runs FDD's running sums),
  /// so the result equals add_frame over t = 0..T−1 bit for bit, whatever the split.
  struct Frames {
    const float* pred = nullptr;  ///< frame t at pred + t · pred_stride
    int64_t pred_stride = 0;      ///< floats
    const float* gt = nullptr;
    int64_t gt_stride = 0;
    const float* pred_frame(int64_t t) const noexcept { return pred + t * pred_stride; }
    const float* gt_frame(int64_t t) const noexcept { return gt + t * gt_stride; }
  };
  /// \throw std::logic_error once frames were added
  void begin_frames();
  /// Thread-safe for disjoint ranges after begin_frames(). NaN/Inf: when an all-vertex metric is
  /// computed, its sum over a frame is finite exactly when all 6V floats of the frame are (finite
  /// floats give finite squares in double), so that pass doubles as the frame's check.
  /// @return the frames of [t0, t1) not known to be finite (all of them without an all-vertex
  ///         metric, else those holding a NaN/Inf): the caller checks these itself
  std::vector<int64_t> compute_frames(const Frames& f, int64_t t0, int64_t t1);
  /// After compute_frames covered [0, T). \throw std::logic_error otherwise
  void commit_frames(const Frames& f);
  /// \throw std::logic_error unless exactly `frames` frames were added
  SequenceScore finish();

 private:
  struct State;
  std::unique_ptr<State> st_;
};

/// Aggregates over sequences by each metric's Aggregation: a plain mean over sequences (in the
/// given order), or pooled over all frames (Σ sum / Σ frames of SequenceScore::pooled), as
/// CodeTalker pools `lve_codetalker` and FaceDiffuser its printed MVE (`mve_pooled`).
/// \note Imitator's released code averages running means (a bug weighting early sequences
///       more); lipbench deliberately uses the plain mean (docs/METRICS.md).
/// \throw InputError if `seqs` is empty, a name is unknown, or a sequence lacks a metric
std::map<std::string, double> aggregate(const std::vector<SequenceScore>& seqs, const std::vector<std::string>& metrics);

}  // namespace lipbench::metrics
