#pragma once
/// \file registry.hpp
/// The one list of metric dialects. Each dialect is one descriptor: its name, unit, direction,
/// the region kind it reads, how it is aggregated over sequences, which per-frame accumulators
/// of the one-pass scorer (metrics::SequenceScorer) it needs, and the function that turns those
/// accumulators into the sequence's value. The scorer, the result JSON, eval's help text, the
/// tables and the docs check (tests/metrics/registry_test.cpp) all read this list.
///
///   for (const metrics::MetricDescriptor& m : metrics::metric_table())
///     std::printf("%s (%s, %s)\n", m.name.c_str(), m.unit.c_str(), metrics::to_string(m.aggregation));
///   std::vector<std::string> names = metrics::parse_metric_list("lip_max,lve_codetalker");
///
/// \note Adding a dialect: one descriptor in registry.cpp (from the accumulators below; a new
///       per-frame quantity also needs a branch in SequenceScorer), its entry in docs/METRICS.md,
///       and a test against an independent reference (docs/METRICS.md, "Adding a dialect").
#include <cstdint>
#include <string>
#include <vector>

#include "metrics/fdd.hpp"
#include "metrics/vertex_error.hpp"

namespace lipbench::metrics {

/// The vertices a metric reads.
enum class RegionKind {
  kLips,         ///< the lip region L (regions file)
  kAllVertices,  ///< every vertex
  kUpperFace,    ///< FDD's upper face U (forehead ∪ eye_region by default)
  kLipPair,      ///< an upper/lower lip vertex pair or two barycentric landmarks
};

/// How per-sequence values become one number.
enum class Aggregation {
  kMeanOverSequences,  ///< plain mean of the per-sequence values, in sequence order
  kPooledFrames,       ///< Σ pooled_sum / Σ pooled_count over all sequences (every frame weighs the same)
  /// plain mean over the sequences that have a value (pooled_count 1); a sequence without one
  /// (pooled_count 0, value NaN) is left out, as Perceptual-3D-Talking-Head's MTM script does
  kMeanOverDefinedSequences,
};

/// Which direction is better.
enum class Better {
  kLower,         ///< smaller is better
  kCloserToZero,  ///< signed; |value| smaller is better
};

/// The JSON/table spellings: "lips", "all_vertices", "upper_face", "lip_pair".
const char* to_string(RegionKind r) noexcept;
/// "mean_over_sequences", "pooled_frames", "mean_over_sequences_with_a_value".
const char* to_string(Aggregation a) noexcept;
/// "lower", "closer_to_zero".
const char* to_string(Better b) noexcept;

/// Per-frame accumulators of the one-pass scorer; a descriptor ORs the ones it reads.
enum Accumulator : unsigned {
  kAllVertexErrors = 1u << 0,  ///< Σ_v ‖P−G‖ over all V per frame (l2_face, mve, mve_pooled)
  kLipErrors = 1u << 1,        ///< max and Σ of ‖P−G‖ over L per frame (lip_max, l2_lip, lve)
  kMeshtalk = 1u << 2,         ///< max over L after centring each frame's lips (lve_meshtalk)
  kFdd = 1u << 3,              ///< per-vertex motion statistics against the template (FDD)
  kVelocity = 1u << 4,         ///< frame-to-frame differences (velocity_error)
  kLipDistance = 1u << 5,      ///< the lip distance curves d_gt, d_pred (lip_sync, lip_distance_bias, mtm)
  kFrames = 1u << 6,           ///< a copy of every aligned frame of P and G (dtw_face_3diface: DTW over whole frames)
};

/// What the frame loop accumulated over one aligned sequence; read by the descriptors' finish().
/// Only the parts named by the requested metrics' accumulators are filled.
struct SequenceTotals {
  int64_t frames = 0;             ///< T, aligned frames
  VertexErrors errors;            ///< kAllVertexErrors / kLipErrors
  double meshtalk_sum_m = 0;      ///< Σ_t of the centred lip max, meters (kMeshtalk)
  FddResult fdd;                  ///< kFdd
  double velocity_error_mm = 0;   ///< kVelocity
  const std::vector<double>* lip_distance_gt = nullptr;    ///< T values, mm (kLipDistance)
  const std::vector<double>* lip_distance_pred = nullptr;  ///< T values, mm (kLipDistance)
  int64_t vertices = 0;                 ///< V
  const float* gt_frames = nullptr;     ///< T×V×3 aligned ground truth, meters (kFrames)
  const float* pred_frames = nullptr;   ///< T×V×3 aligned prediction, meters (kFrames)
};

/// One sequence's value of a metric. Pooled dialects also give what they pool over sequences.
struct MetricValue {
  double value = 0;          ///< the per-sequence value, in the metric's unit
  double pooled_sum = 0;     ///< kPooledFrames: the sequence's sum; kMeanOverDefinedSequences: the value or 0
  int64_t pooled_count = 0;  ///< kPooledFrames: the frames behind pooled_sum; kMeanOverDefinedSequences: 1 or 0
};

/// One metric dialect.
struct MetricDescriptor {
  std::string name;         ///< id used by --metrics and as the JSON key, e.g. "lip_max"
  std::string unit;         ///< "mm", "m", "m^2", "mm/frame"
  std::string dialect;      ///< whose definition: "imitator", "codetalker", "facediffuser", "meshtalk", "lipbench"
  Aggregation aggregation;  ///< over sequences
  RegionKind region;        ///< what it reads
  Better better;            ///< direction
  std::string description;  ///< one-line formula (JSON "description", report tooltips)
  unsigned accumulators;    ///< Accumulator bits the scorer must fill
  int min_frames;           ///< fewest aligned frames it is defined for
  MetricValue (*finish)(const SequenceTotals&);  ///< the sequence's value from the accumulators
  /// Part of `--metrics all`. The dialects added after the result-JSON contract was fixed are not
  /// (an eval without --metrics or --protocol keeps its output): name them, or use a protocol.
  bool in_all = true;
};
/// The older name, kept for readers of the result-JSON code.
using MetricInfo = MetricDescriptor;

/// Every dialect, in report order: lip_sync, lip_max, l2_lip, l2_lip_imitator, l2_face,
/// lve_codetalker, lve_meshtalk, fdd_codetalker, fdd_abs, mve, mve_pooled, velocity_error, then
/// the dialects outside "all": lve_3diface, dtw_face_3diface, lip_distance_bias, mtm.
const std::vector<MetricDescriptor>& metric_table();

/// \throw OptionError("metrics", "unknown metric 'x' (valid: ...)") for an unknown name
const MetricDescriptor& metric_info(const std::string& name);

/// The names of metric_table(), comma-separated (help texts and error messages).
std::string metric_names_text();

/// Parses `--metrics`: "all" (the descriptors with in_all), or a comma-separated list of names (spaces around names ignored,
/// repeated names kept once, in first-seen order).
/// \throw OptionError("metrics", ...) for an empty list, an empty item or an unknown name
std::vector<std::string> parse_metric_list(const std::string& spec);

/// True when `name` (a metric_table() name) reads region kind `r`.
bool metric_reads(const std::string& name, RegionKind r);

}  // namespace lipbench::metrics
