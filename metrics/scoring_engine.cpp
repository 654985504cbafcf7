#include "metrics/scoring_engine.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/finite.hpp"
#include "core/progress.hpp"
#include "core/signals.hpp"
#include "metrics/alignment.hpp"
#include "metrics/frame_kernels.hpp"

namespace lipbench::metrics {
namespace {

/// Frames read per step: about 128 KiB per array, so that the read buffers and the frames being
/// scored stay in the CPU cache (a read into a cache-resident buffer costs about half of one into
/// a sequence-sized buffer, bench/RESULTS.md).
int64_t chunk_frames(int64_t vertices) {
  const int64_t frame_bytes = std::max<int64_t>(1, vertices * 3 * static_cast<int64_t>(sizeof(float)));
  return std::clamp<int64_t>((int64_t{128} << 10) / frame_bytes, 1, 64);
}

/// Per-thread read buffers (a few frames each), reused across sequences.
struct FrameBuffers {
  std::vector<float> gt, pred;
};

/// k frames of `v` from frame t0 on: frame j of the chunk is at data + j * stride.
struct Chunk {
  const float* data = nullptr;
  int64_t stride = 0;
  const float* frame(int64_t j) const noexcept { return data + j * stride; }
};

/// Mapped arrays are read through the file into `buf` (pread: a read into a small reused buffer
/// costs less than faulting in the mapped pages where page faults are expensive, bench/RESULTS.md
/// "Machine notes", and the map's pages never become resident); owned buffers are used in place.
Chunk read_chunk(const VertexArray& v, int64_t t0, int64_t k, std::vector<float>& buf) {
  if (!v.pages) return {v.frame(t0), v.frame_stride};
  const size_t n = static_cast<size_t>(k * v.vertices * 3);
  if (buf.size() < n) buf.resize(n);
  VertexArray sub = v;
  sub.data = v.frame(t0);
  sub.frames = k;
  sub.copy_frames_to(buf.data());
  return {buf.data(), v.vertices * 3};
}

std::string nonfinite_message(int64_t frame) { return "NaN/Inf in vertex data at frame " + std::to_string(frame); }

/// The streamed pass of score_one (see there): chunks of frames read, checked and scored. A frame
/// pair the scorer proves finite (SequenceScorer::add_frame) is not scanned again; every other
/// prediction frame is scanned in file order, so the first bad one is found whatever the metrics.
void stream_frames(const EvalItem& item, const AlignedPair& a, const VertexArray& pred_file,
                   std::optional<SequenceScorer>& scorer, std::exception_ptr settings_error, FrameBuffers& bufs) {
  std::exception_ptr gt_error;
  bool scoring = scorer.has_value();
  const int64_t V = pred_file.vertices, n = a.gt.frames, ps = a.pred_stride, K = chunk_frames(V);
  const size_t floats = static_cast<size_t>(V) * 3;
  for (int64_t i0 = 0; i0 < pred_file.frames; i0 += K) {
    const int64_t k = std::min(K, pred_file.frames - i0);
    const Chunk pc = read_chunk(pred_file, i0, k, bufs.pred);
    // Aligned frames t whose prediction frame t·ps lies in [i0, i0 + k).
    const int64_t t0 = (i0 + ps - 1) / ps, t1 = std::min(n, (i0 + k + ps - 1) / ps);
    const Chunk gc = scoring && t0 < t1 ? read_chunk(a.gt, t0, t1 - t0, bufs.gt) : Chunk{};
    for (int64_t j = 0; j < k; ++j) {
      const int64_t i = i0 + j;
      const float* p = pc.frame(j);
      if (scoring && i % ps == 0 && i / ps < n) {
        const int64_t t = i / ps;
        const float* g = gc.frame(t - t0);
        if (scorer->add_frame(p, g)) continue;
        if (any_nonfinite_floats(p, floats)) throw FormatError(item.pred_source, nonfinite_message(i));
        if (any_nonfinite_floats(g, floats)) {
          gt_error = std::make_exception_ptr(FormatError(item.gt_source, nonfinite_message(t * a.gt_stride)));
          scoring = false;
        }
      } else if (any_nonfinite_floats(p, floats)) {
        throw FormatError(item.pred_source, nonfinite_message(i));
      }
    }
  }
  if (gt_error) std::rethrow_exception(gt_error);
  if (settings_error) std::rethrow_exception(settings_error);
}

/// score_one for a sequence held in memory: the aligned frames are scored on `threads` threads
/// (contiguous ranges, per-frame results reduced in frame order) and checked for NaN/Inf with
/// the same outcome as the streamed pass: the first bad prediction frame in file order, else the
/// first bad ground-truth frame. Frames the scoring pass proved finite are not read again; the
/// others are checked by the thread that scored them.
void score_in_memory(const EvalItem& item, const AlignedPair& a, const VertexArray& pred_file,
                     SequenceScorer& scorer, int threads) {
  const int64_t n = a.gt.frames, ps = a.pred_stride;
  const size_t floats = static_cast<size_t>(pred_file.vertices) * 3;
  const SequenceScorer::Frames f{a.pred.data, a.pred.frame_stride, a.gt.data, a.gt.frame_stride};
  scorer.begin_frames();
  // Chunks of frames taken in turn by whichever thread is free (the calling thread starts at
  // once; a helper that the OS schedules late takes fewer), each chunk's findings kept in its
  // slot, so that the outcome does not depend on who scored what.
  const int k = static_cast<int>(std::clamp<int64_t>(threads, 1, n));
  const int64_t chunk = k == 1 ? n : std::max<int64_t>(1, (n + 8 * k - 1) / (8 * k));
  const int64_t chunks = (n + chunk - 1) / chunk;
  struct Found {
    int64_t pred = -1, gt = -1;  ///< first aligned frame of the chunk with a NaN/Inf in the prediction / the ground truth
    std::exception_ptr error;
  };
  std::vector<Found> found(static_cast<size_t>(chunks));
  std::atomic<int64_t> next{0};
  auto work = [&] {
    for (int64_t c; (c = next.fetch_add(1)) < chunks;) {
      Found& r = found[static_cast<size_t>(c)];
      try {
        for (int64_t t : scorer.compute_frames(f, c * chunk, std::min(n, (c + 1) * chunk))) {
          if (r.pred < 0 && any_nonfinite_floats(f.pred_frame(t), floats)) r.pred = t;
          if (r.gt < 0 && any_nonfinite_floats(f.gt_frame(t), floats)) r.gt = t;
        }
      } catch (...) {
        r.error = std::current_exception();
      }
    }
  };
  {
    std::vector<std::thread> pool;
    for (int w = 1; w < k; ++w) pool.emplace_back(work);
    work();
    for (auto& th : pool) th.join();
  }
  for (const Found& r : found)
    if (r.error) std::rethrow_exception(r.error);
  int64_t bad_pred = -1, bad_gt = -1;  // first over the chunks, which are in frame order
  for (const Found& r : found) {
    if (bad_pred < 0) bad_pred = r.pred;
    if (bad_gt < 0) bad_gt = r.gt;
  }
  // Prediction frames in file order: the scored ones up to the first bad one are known, those
  // never scored (strided out, or beyond the ground truth) are checked here.
  const int64_t scan_end = bad_pred >= 0 ? bad_pred * ps : pred_file.frames;
  for (int64_t i = 0; i < scan_end; ++i) {
    if (i % ps == 0 && i / ps < n) continue;
    if (any_nonfinite_floats(pred_file.frame(i), floats)) throw FormatError(item.pred_source, nonfinite_message(i));
  }
  if (bad_pred >= 0) throw FormatError(item.pred_source, nonfinite_message(bad_pred * ps));
  if (bad_gt >= 0) throw FormatError(item.gt_source, nonfinite_message(bad_gt * a.gt_stride));
  scorer.commit_frames(f);
}

/// One pass over the prediction file in chunks: every predicted frame is checked for NaN/Inf,
/// the aligned ground-truth frames are read alongside, checked and scored. Errors keep the order
/// of a check-everything-first pass: a bad prediction frame (first in file order), then a bad
/// ground-truth frame among the scored ones, then a settings error from the scorer.
SequenceOutcome score_one(size_t index, const EvalItem& item, PredictionSource& source, const ScoreSettings& base,
                          const EvalOptions& opt, FrameBuffers& bufs) {
  const LoadedPrediction loaded = source.load(index);
  const VertexArray& pred_file = loaded.vertices;
  const double pred_fps = loaded.fps > 0 ? loaded.fps : opt.pred_fps;
  if (pred_file.vertices != item.gt.vertices)
    throw FormatError(item.pred_source, "has " + std::to_string(pred_file.vertices) + " vertices, the ground truth of '" +
                                            item.id + "' has " + std::to_string(item.gt.vertices));
  const VertexArray gt = item.load_gt ? item.load_gt() : item.gt;
  const AlignedPair a = align_frames(pred_file, pred_fps, gt, opt.gt_fps);  // its errors: located_in
  if (a.gt.frames == 0) throw FormatError(item.pred_source, "no frames to compare after alignment");
  ScoreSettings s = base;
  s.template_positions = item.template_positions;
  s.keep_curves = opt.keep_curves;
  std::optional<SequenceScorer> scorer;
  std::exception_ptr settings_error;
  try {
    scorer.emplace(a.gt.frames, a.gt.vertices, s);
  } catch (...) {
    settings_error = std::current_exception();
  }
  if (scorer && opt.frame_threads > 0 && !pred_file.pages && !a.gt.pages) {
    score_in_memory(item, a, pred_file, *scorer, opt.frame_threads);
  } else {
    stream_frames(item, a, pred_file, scorer, std::move(settings_error), bufs);
  }
  SequenceOutcome o;
  o.id = item.id;
  o.subject = item.subject;
  o.condition = item.condition;
  o.sample = item.sample;
  o.frames = a.gt.frames;
  o.frames_dropped = a.frames_dropped;
  o.gt_frames = a.gt_frames_in;
  o.pred_frames = a.pred_frames_in;
  o.gt_stride = a.gt_stride;
  o.pred_fps = pred_fps;
  o.pred_source = item.pred_source;
  o.score = scorer->finish();
  source.scored(index, loaded, a);
  return o;
}

/// The error being handled, placed in `item`'s prediction file when it names no file (an error
/// of the alignment or of the scorer about this sequence: core/error.hpp rethrow_located).
std::exception_ptr located_in(const EvalItem& item) {
  if (item.pred_source.empty()) return std::current_exception();  // arrays in memory (Python)
  try {
    rethrow_located(item.pred_source);
  } catch (...) {
    return std::current_exception();
  }
}

}  // namespace

void PredictionSource::scored(size_t, const LoadedPrediction&, const AlignedPair&) {}

EvalOutcome score_items(const std::vector<EvalItem>& items, PredictionSource& source, const ScoreSettings& settings,
                        const EvalOptions& opt) {
  EvalOutcome out;
  out.metrics = settings.metrics;
  out.sequences.resize(items.size());
  std::vector<std::exception_ptr> errors(items.size());
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  Progress progress("eval", static_cast<int64_t>(items.size()), opt.progress && Progress::default_enabled());
  std::mutex progress_mutex;
  auto worker = [&] {
    FrameBuffers bufs;
    for (;;) {
      size_t i = next.fetch_add(1);
      if (i >= items.size() || failed.load() || interrupted()) return;
      try {
        out.sequences[i] = score_one(i, items[i], source, settings, opt, bufs);
      } catch (...) {
        errors[i] = located_in(items[i]);
        failed.store(true);
      }
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress.tick();
    }
  };
  int n = std::max(1, std::min<int>(opt.threads, static_cast<int>(items.size())));
  std::vector<std::thread> pool;
  for (int t = 1; t < n; ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  progress.done();
  check_interrupted();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);

  std::vector<SequenceScore> scores;
  scores.reserve(out.sequences.size());
  for (const auto& s : out.sequences) scores.push_back(s.score);
  out.summary = aggregate(scores, settings.metrics);
  int64_t stride = out.sequences.empty() ? 1 : out.sequences.front().gt_stride;
  out.alignment_policy = (stride > 1 ? "gt[::" + std::to_string(stride) + "]" : std::string("gt as is")) +
                         ", then both truncated to the shorter";
  for (const auto& s : out.sequences)
    if (s.frames_dropped > 2) {
      // Which side is longer after alignment, and by how much (both at the common rate).
      const int64_t gt_aligned = (s.gt_frames + s.gt_stride - 1) / s.gt_stride;
      const bool pred_longer = s.frames >= gt_aligned;
      char rates[160];
      std::snprintf(rates, sizeof rates, "gt %lld frames at %g fps → %lld; pred %lld frames at %g fps",
                    static_cast<long long>(s.gt_frames), opt.gt_fps, static_cast<long long>(gt_aligned),
                    static_cast<long long>(s.pred_frames), s.pred_fps);
      out.warnings.push_back(s.id + ": the " + (pred_longer ? "prediction" : "ground truth") + " is " +
                             std::to_string(s.frames_dropped) + " frames longer after alignment (" + rates + "); " +
                             std::to_string(s.frames_dropped) + " frames dropped");
    }
  return out;
}

}  // namespace lipbench::metrics
