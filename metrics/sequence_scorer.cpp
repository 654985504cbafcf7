#include "metrics/sequence_scorer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <set>
#include <stdexcept>

#include "core/error.hpp"
#include "metrics/fdd.hpp"
#include "metrics/frame_kernels.hpp"
#include "metrics/input_checks.hpp"
#include "metrics/lip_sync.hpp"
#include "metrics/lve.hpp"
#include "metrics/velocity.hpp"
#include "metrics/vertex_error.hpp"

namespace lipbench::metrics {

namespace {

/// Distance in mm between the lip points of one frame (pair or landmarks, as set).
double frame_lip_distance(const float* f, const ScoreSettings& s) {
  return s.lip_landmarks ? frame_lip_distance_mm(f, s.lip_landmarks->first, s.lip_landmarks->second)
                         : frame_lip_distance_mm(f, *s.lip_pair);
}

}  // namespace

struct SequenceScorer::State {
  ScoreSettings s;
  int64_t T = 0, V = 0, t = 0;
  std::vector<const MetricDescriptor*> want;  ///< requested metrics, each once, in name order
  bool need_all = false, need_lip_err = false, need_err = false, need_meshtalk = false, need_fdd = false,
       need_vel = false, need_lipdist = false, keep_lip_max = false, need_frames = false;
  const int32_t* lips = nullptr;
  size_t n_lips = 0;
  std::vector<double> sq;
  VertexErrorAccumulator err;
  double meshtalk_sum = 0;
  std::optional<FddAccumulator> fdd_acc;
  std::optional<VelocityErrorAccumulator> vel;
  std::vector<double> d_gt, d_pred, lip_max_curve;
  // begin_frames / compute_frames / commit_frames: one slot per frame
  bool slots = false;
  std::vector<FrameErrorStats> frame_err;
  std::vector<double> frame_meshtalk, frame_vel;
  std::vector<uint8_t> frame_done;
  std::vector<float> gt_frames, pred_frames;  ///< kFrames: every aligned frame, T×V×3
  std::vector<double> prev, vsq;  ///< add_frame's velocity state: P−G of the previous frame, scratch

  /// What one aligned frame contributes, before it is added to the running sums.
  struct FrameResult {
    FrameErrorStats err;
    double meshtalk = 0, vel = 0;
    bool checked = false;  ///< the all-vertex error is finite: every coordinate of both frames is
  };
  /// The per-frame work of add_frame and compute_frames (everything but FDD, whose running sums
  /// are taken in frame order by the caller): frame i = (p, g); `sq_scratch`: V doubles;
  /// `prev` holds P−G of frame i−1 (zeros for frame 0) and is updated; `vsq`: V doubles.
  /// Per-frame curves and the kFrames copies are written into slot i.
  FrameResult frame(const float* p, const float* g, size_t i, double* sq_scratch, double* prev_pg, double* vsq_scratch) {
    FrameResult r;
    if (need_err) {
      if (need_all && need_vel) {  // one pass over the frame for both
        const double sum_all = squared_distances_velocity_sum_sqrt(p, g, V, sq_scratch, prev_pg, vsq_scratch, &r.vel);
        r.err = frame_error_stats_from_squares_sum(sum_all, sq_scratch, lips, n_lips);
      } else {
        r.err = frame_error_stats(p, g, V, lips, n_lips, need_all, sq_scratch);
      }
      r.checked = need_all && std::isfinite(r.err.sum_all);
      if (keep_lip_max) lip_max_curve[i] = std::sqrt(r.err.lip_max_sq) * 1000.0;
    }
    if (need_meshtalk) r.meshtalk = meshtalk_frame_max(p, g, lips, s.lips->size());
    if (need_vel && !need_all) {  // else fused above
      velocity_squared(p, g, V, prev_pg, vsq_scratch);
      r.vel = sum_sqrt(vsq_scratch, V);
    }
    if (need_lipdist) {
      d_gt[i] = frame_lip_distance(g, s);
      d_pred[i] = frame_lip_distance(p, s);
    }
    if (need_frames) {  // the whole-sequence dialects (kFrames): each frame into its own slot
      const size_t n = static_cast<size_t>(V) * 3;
      std::copy(g, g + n, gt_frames.data() + i * n);
      std::copy(p, p + n, pred_frames.data() + i * n);
    }
    return r;
  }
};

SequenceScorer::SequenceScorer(int64_t frames, int64_t vertices, const ScoreSettings& s) : st_(std::make_unique<State>()) {
  if (frames <= 0) throw InputError(InputName("sequence"), "no frames to score (empty after alignment)");
  if (vertices <= 0) throw InputError(InputName("sequence"), "no vertices to score");
  if (s.metrics.empty()) throw OptionError("metrics", "no metrics requested");
  State& z = *st_;
  z.s = s;
  std::set<std::string> names(s.metrics.begin(), s.metrics.end());
  for (const std::string& name : names) z.want.push_back(&metric_info(name));

  const int64_t T = frames, V = vertices;
  z.T = T;
  z.V = V;
  const bool has_lip_points = s.lip_landmarks.has_value() || s.lip_pair.has_value();
  unsigned acc = 0;
  bool uses_lips = s.keep_curves, uses_upper = false;
  for (const MetricDescriptor* m : z.want) {
    const std::string& name = m->name;
    if (m->region == RegionKind::kLips && s.lips == nullptr)
      throw OptionError("metrics", "metric " + name + " needs the lip region");
    if (m->region == RegionKind::kUpperFace && s.upper_face == nullptr)
      throw OptionError("metrics", "metric " + name + " needs the upper-face region");
    if (m->region == RegionKind::kUpperFace && s.template_positions == nullptr)
      throw InputError(InputName("subject template"), "metric " + name + " needs the subject's template mesh");
    if (m->region == RegionKind::kLipPair && !has_lip_points)
      throw OptionError("metrics", "metric " + name + " needs a lip pair (" + option_ref("lip_pair") + " U,L) or lip landmarks");
    acc |= m->accumulators;
    uses_lips = uses_lips || m->region == RegionKind::kLips;
    uses_upper = uses_upper || m->region == RegionKind::kUpperFace;
  }
  for (const MetricDescriptor* m : z.want)
    if (T < m->min_frames)
      throw InputError(InputName("sequence"), m->name + " needs at least " + std::to_string(m->min_frames) + " frames, got " +
                               std::to_string(T));
  // Regions are checked when something uses them (a dataset's unused region may not fit).
  if (s.lips && uses_lips) check_region(*s.lips, V, "lip region");
  if (uses_upper) check_region(*s.upper_face, V, "upper-face region");
  const bool has_lips = s.lips != nullptr && uses_lips;
  // What the frame loop has to compute: the union of the requested metrics' accumulators.
  z.need_all = (acc & kAllVertexErrors) != 0;
  z.need_lip_err = has_lips && ((acc & kLipErrors) != 0 || s.keep_curves);
  z.need_err = z.need_all || z.need_lip_err;
  z.need_meshtalk = (acc & kMeshtalk) != 0;
  z.need_fdd = (acc & kFdd) != 0;
  z.need_vel = (acc & kVelocity) != 0;
  z.need_lipdist = has_lip_points && ((acc & kLipDistance) != 0 || s.keep_curves);
  z.keep_lip_max = s.keep_curves && has_lips;
  z.need_frames = (acc & kFrames) != 0;
  if (z.need_lipdist) {
    if (s.lip_landmarks) {
      check_landmark(s.lip_landmarks->first, V, "upper lip landmark");
      check_landmark(s.lip_landmarks->second, V, "lower lip landmark");
    } else if (s.lip_pair) {
      for (int32_t v : {s.lip_pair->upper, s.lip_pair->lower})
        if (v < 0 || v >= V)
          throw OptionError("lip_pair", "vertex " + std::to_string(v) + " is outside [0, " + std::to_string(V) + ")");
    }
  }

  z.lips = s.lips ? s.lips->data() : nullptr;
  z.n_lips = z.need_lip_err ? s.lips->size() : 0;
  z.sq.resize(z.need_all ? static_cast<size_t>(V) : 0);
  if (z.need_fdd) z.fdd_acc.emplace(s.template_positions, *s.upper_face);
  if (z.need_vel) {
    z.vel.emplace(V);
    z.prev.assign(static_cast<size_t>(3 * V), 0.0);
    z.vsq.resize(static_cast<size_t>(V));
  }
  if (z.need_lipdist) {
    z.d_gt.resize(static_cast<size_t>(T));
    z.d_pred.resize(static_cast<size_t>(T));
  }
  if (z.keep_lip_max) z.lip_max_curve.resize(static_cast<size_t>(T));
  if (z.need_frames) {
    z.gt_frames.resize(static_cast<size_t>(T * V * 3));
    z.pred_frames.resize(static_cast<size_t>(T * V * 3));
  }
}

SequenceScorer::~SequenceScorer() = default;
SequenceScorer::SequenceScorer(SequenceScorer&&) noexcept = default;
SequenceScorer& SequenceScorer::operator=(SequenceScorer&&) noexcept = default;

int64_t SequenceScorer::frames() const noexcept { return st_->T; }
int64_t SequenceScorer::frames_added() const noexcept { return st_->t; }

bool SequenceScorer::add_frame(const float* p, const float* g) {
  State& z = *st_;
  if (z.t >= z.T) throw std::logic_error("SequenceScorer::add_frame: more frames than announced");
  const size_t t = static_cast<size_t>(z.t++);
  const State::FrameResult r = z.frame(p, g, t, z.sq.data(), z.prev.data(), z.vsq.data());
  if (z.need_err) z.err.add(r.err);
  if (z.need_meshtalk) z.meshtalk_sum += r.meshtalk;
  if (z.need_fdd) z.fdd_acc->add_frame(p, g);
  if (z.need_vel) z.vel->add_frame_sum(r.vel);
  return r.checked;
}

void SequenceScorer::begin_frames() {
  State& z = *st_;
  if (z.t != 0 || z.slots) throw std::logic_error("SequenceScorer::begin_frames: frames were already added");
  z.slots = true;
  const auto T = static_cast<size_t>(z.T);
  if (z.need_err) z.frame_err.resize(T);
  if (z.need_meshtalk) z.frame_meshtalk.resize(T);
  if (z.need_vel) z.frame_vel.resize(T);
  z.frame_done.assign(T, 0);
}

std::vector<int64_t> SequenceScorer::compute_frames(const Frames& f, int64_t t0, int64_t t1) {
  State& z = *st_;
  if (!z.slots || t0 < 0 || t1 > z.T || t0 > t1) throw std::logic_error("SequenceScorer::compute_frames: bad range or no begin_frames");
  std::vector<int64_t> unchecked;
  const auto V = static_cast<size_t>(z.V);
  std::vector<double> sq(z.need_all ? V : 0);
  std::vector<double> prev(z.need_vel ? 3 * V : 0, 0.0), vsq(z.need_vel ? V : 0);
  // The velocity of frame t needs P−G of frame t−1: recomputed for the range's first frame
  // (the same kernel, so prev holds the same values as in a sequential pass).
  if (z.need_vel && t0 > 0) velocity_squared(f.pred_frame(t0 - 1), f.gt_frame(t0 - 1), z.V, prev.data(), vsq.data());
  for (int64_t t = t0; t < t1; ++t) {
    const auto i = static_cast<size_t>(t);
    const State::FrameResult r = z.frame(f.pred_frame(t), f.gt_frame(t), i, sq.data(), prev.data(), vsq.data());
    if (z.need_err) z.frame_err[i] = r.err;
    if (z.need_meshtalk) z.frame_meshtalk[i] = r.meshtalk;
    if (z.need_vel) z.frame_vel[i] = r.vel;
    z.frame_done[i] = 1;
    if (!r.checked) unchecked.push_back(t);
  }
  return unchecked;
}

void SequenceScorer::commit_frames(const Frames& f) {
  State& z = *st_;
  if (!z.slots || z.t != 0) throw std::logic_error("SequenceScorer::commit_frames: no begin_frames, or committed twice");
  for (uint8_t d : z.frame_done)
    if (!d) throw std::logic_error("SequenceScorer::commit_frames: not every frame was computed");
  // In frame order, exactly the additions add_frame makes.
  for (int64_t t = 0; t < z.T; ++t) {
    const auto i = static_cast<size_t>(t);
    if (z.need_err) z.err.add(z.frame_err[i]);
    if (z.need_meshtalk) z.meshtalk_sum += z.frame_meshtalk[i];
    if (z.need_fdd) z.fdd_acc->add_frame(f.pred_frame(t), f.gt_frame(t));
    if (z.need_vel) z.vel->add_frame_sum(z.frame_vel[i]);
  }
  z.t = z.T;
}

SequenceScore SequenceScorer::finish() {
  State& z = *st_;
  if (z.t != z.T)
    throw std::logic_error("SequenceScorer::finish: " + std::to_string(z.t) + " of " + std::to_string(z.T) + " frames added");
  SequenceTotals tot;
  tot.frames = z.T;
  tot.errors = z.err.result(z.V, z.n_lips);
  tot.meshtalk_sum_m = z.meshtalk_sum;
  if (z.need_fdd) tot.fdd = z.fdd_acc->result();
  if (z.need_vel) tot.velocity_error_mm = z.vel->result_mm();
  tot.lip_distance_gt = &z.d_gt;
  tot.lip_distance_pred = &z.d_pred;
  tot.vertices = z.V;
  tot.gt_frames = z.gt_frames.data();
  tot.pred_frames = z.pred_frames.data();
  SequenceScore out;
  for (const MetricDescriptor* m : z.want) {
    const MetricValue v = m->finish(tot);
    out.values[m->name] = v.value;
    if (m->aggregation != Aggregation::kMeanOverSequences) out.pooled[m->name] = {v.pooled_sum, v.pooled_count};
  }
  if (z.s.keep_curves) {
    out.lip_distance_gt = std::move(z.d_gt);
    out.lip_distance_pred = std::move(z.d_pred);
    out.lip_max_per_frame = std::move(z.lip_max_curve);
  }
  return out;
}

SequenceScore score_sequence(const VertexArray& pred, const VertexArray& gt, const ScoreSettings& s) {
  check_same_shape(pred, gt);
  SequenceScorer scorer(pred.frames, pred.vertices, s);
  for (int64_t t = 0; t < pred.frames; ++t) scorer.add_frame(pred.frame(t), gt.frame(t));
  return scorer.finish();
}

std::map<std::string, double> aggregate(const std::vector<SequenceScore>& seqs, const std::vector<std::string>& metrics) {
  if (seqs.empty()) throw InputError(InputName("sequences"), "none to aggregate");
  std::map<std::string, double> out;
  for (const std::string& name : metrics) {
    const MetricDescriptor& info = metric_info(name);
    for (size_t i = 0; i < seqs.size(); ++i)
      if (seqs[i].values.count(name) == 0)
        throw InputError(InputName("sequences"), "sequence " + std::to_string(i) + " has no value for metric " + name);
    if (info.aggregation != Aggregation::kMeanOverSequences) {
      // Pooled frames, or the mean over the sequences with a value (each pools 1 or 0).
      double sum = 0;
      int64_t frames = 0;
      for (const SequenceScore& q : seqs) {
        auto it = q.pooled.find(name);
        if (it == q.pooled.end()) continue;
        sum += it->second.first;
        frames += it->second.second;
      }
      if (frames == 0 && info.aggregation == Aggregation::kMeanOverDefinedSequences) {
        out[name] = std::numeric_limits<double>::quiet_NaN();  // no sequence has a value (JSON null)
        continue;
      }
      if (frames == 0) throw InputError(InputName("sequences"), name + ": no frames to pool");
      out[name] = sum / static_cast<double>(frames);
    } else {
      double sum = 0;
      for (const SequenceScore& q : seqs) sum += q.values.at(name);
      out[name] = sum / static_cast<double>(seqs.size());
    }
  }
  return out;
}

}  // namespace lipbench::metrics
