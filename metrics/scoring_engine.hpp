#pragma once
/// \file scoring_engine.hpp
/// The threaded scoring engine: scores a set of (prediction, ground truth) sequence pairs with
/// the sequence scorer (metrics/sequence_scorer.hpp) — parallel over sequences, bit-identical for
/// any thread count — checking every frame it reads for NaN/Inf, and aggregates them. No file
/// I/O: predictions arrive through a loader so that only a few sequences are resident at a time.
/// The result JSON is written from its outcome by reports/result_json.hpp.
///
///   std::vector<EvalItem> items = ...;            // id, gt view, sources, template
///   MySource source;                              // a PredictionSource: loads item i's prediction
///   EvalOutcome out = score_items(items, source, settings, {.threads = 2});
#include <cstddef>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/dataset_model.hpp"
#include "core/vertex_array.hpp"
#include "metrics/alignment.hpp"
#include "metrics/sequence_scorer.hpp"

namespace lipbench::metrics {

/// A prediction as its loader returns it.
struct LoadedPrediction {
  VertexArray vertices;  ///< T_p×V×3, meters
  double fps = 0;        ///< its frame rate; 0 = EvalOptions::pred_fps
};

/// One (prediction, ground truth) pair to score; its prediction comes from a PredictionSource.
struct EvalItem {
  std::string id;
  std::string subject;
  std::string condition;                 ///< set when several conditions of one sequence are scored
  int64_t sample = -1;                   ///< k of a `_sample_<k>` prediction; -1 = none
  VertexArray gt;                        ///< T_g×V×3, meters, at `gt_fps`
  std::string gt_source;                 ///< file of the ground truth (for error messages)
  std::string pred_source;               ///< file of the prediction
  const double* template_positions = nullptr;  ///< V×3, meters, Template::positions_f64 (FDD), may be null
  /// Set when the ground truth is computed per sequence (3D MEAD's FLAME parameters): called once,
  /// on the scoring thread, in place of reading `gt` (which then only holds the frame and vertex
  /// counts), so that only the sequences being scored are in memory.
  std::function<VertexArray()> load_gt;
};

/// Where the engine gets the predictions from. The caller implements it (pipeline/ loads a file,
/// converts and checks it; the Python module hands over arrays), so that the engine knows nothing
/// of files, units or sanity checks and never calls back into a higher layer.
///
///   struct Held : metrics::PredictionSource {
///     metrics::LoadedPrediction load(size_t i) override { return {views[i], 30}; }
///   };
class PredictionSource {
 public:
  virtual ~PredictionSource() = default;
  /// The prediction of item `i` (T_p×V×3, meters). Called once per item, from any of the scoring
  /// threads at once for different items. \throw lipbench::Error (the item's error, rethrown)
  virtual LoadedPrediction load(size_t i) = 0;
  /// Called once item `i` is scored, with its prediction as load() returned it and its alignment
  /// with the ground truth (views that keep their buffers alive), from the thread that scored it:
  /// a source that needs the predictions again (pipeline's sample metrics) keeps them here instead
  /// of loading and aligning them a second time. The default keeps nothing.
  virtual void scored(size_t i, const LoadedPrediction& prediction, const AlignedPair& aligned);
};

struct EvalOptions {
  double gt_fps = 60;
  double pred_fps = 30;
  int threads = 1;
  /// > 0: a sequence whose prediction and ground truth are both in memory (no mapped pages) is
  /// scored in one go, its frames split over this many threads (SequenceScorer::compute_frames;
  /// values and errors identical to the streamed pass). 0: streamed in chunks (`lipbench eval`).
  int frame_threads = 0;
  bool keep_curves = false;  ///< keep per-frame curves (plots)
  bool progress = true;
};

struct SequenceOutcome {
  std::string id;
  std::string subject;
  std::string condition;       ///< EvalItem::condition
  int64_t sample = -1;         ///< EvalItem::sample (JSON "sample" when >= 0)
  int64_t frames = 0;          ///< frames scored (after alignment)
  int64_t frames_dropped = 0;  ///< frames cut by truncation
  int64_t gt_frames = 0;       ///< ground-truth frames before alignment
  int64_t pred_frames = 0;     ///< predicted frames before alignment
  int64_t gt_stride = 1;
  double pred_fps = 0;         ///< the prediction's frame rate
  std::string pred_source;
  SequenceScore score;
};

struct EvalOutcome {
  std::vector<SequenceOutcome> sequences;      ///< in the order of the items
  std::map<std::string, double> summary;       ///< aggregated per metric
  std::vector<std::string> metrics;            ///< metrics computed
  std::string alignment_policy;
  std::vector<std::string> warnings;
};

/// Scores every item, its prediction from `source.load(i)`. The ground truth's used frames are checked for NaN/Inf (FormatError naming
/// the file and the frame). The first failing item in item order is rethrown, whatever the threads.
EvalOutcome score_items(const std::vector<EvalItem>& items, PredictionSource& source, const ScoreSettings& settings,
                        const EvalOptions& opt);

}  // namespace lipbench::metrics
