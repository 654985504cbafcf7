#include "reports/evaluation.hpp"

#include <atomic>
#include <cmath>
#include <exception>
#include <mutex>
#include <thread>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/finite.hpp"
#include "core/progress.hpp"
#include "core/version.hpp"
#include "metrics/alignment.hpp"

namespace lipbench::reports {
namespace {

void check_finite(const VertexArray& v, int64_t stride, const std::string& file) {
  const int64_t t = first_nonfinite_frame(v);
  if (t >= 0) throw FormatError(file, "NaN/Inf in vertex data at frame " + std::to_string(t * stride));
}

/// Per-thread buffers the aligned frames are copied into: reused across sequences so that their
/// pages stay mapped, which makes reading a sequence a plain file read.
struct FrameBuffers {
  std::vector<float> gt, pred;
};

VertexArray into_buffer(const VertexArray& v, std::vector<float>& buf) {
  buf.resize(static_cast<size_t>(v.frames * v.vertices * 3));
  v.copy_frames_to(buf.data());
  VertexArray out;
  out.data = buf.data();
  out.frames = v.frames;
  out.vertices = v.vertices;
  out.frame_stride = v.vertices * 3;
  return out;
}

SequenceOutcome score_one(const EvalItem& item, const metrics::ScoreSettings& base, const EvalOptions& opt,
                          FrameBuffers& bufs) {
  VertexArray pred_file = item.load_pred();
  if (pred_file.vertices != item.gt.vertices)
    throw FormatError(item.pred_source, "has " + std::to_string(pred_file.vertices) + " vertices, the ground truth of '" +
                                            item.id + "' has " + std::to_string(item.gt.vertices));
  metrics::AlignedPair a = metrics::align_frames(pred_file, opt.pred_fps, item.gt, opt.gt_fps);
  if (a.gt.frames == 0) throw FormatError(item.pred_source, "no frames to compare after alignment");
  // The prediction is checked whole (a NaN past the ground truth's end is still a broken file);
  // the ground truth only in the frames that are scored.
  VertexArray whole_pred = into_buffer(pred_file, bufs.pred);
  check_finite(whole_pred, 1, item.pred_source);
  VertexArray pred = whole_pred.every(a.pred_stride).first(a.pred.frames);
  VertexArray gt = into_buffer(a.gt, bufs.gt);
  check_finite(gt, a.gt_stride, item.gt_source);
  metrics::ScoreSettings s = base;
  s.template_positions = item.template_positions;
  s.keep_curves = opt.keep_curves;
  SequenceOutcome o;
  o.id = item.id;
  o.subject = item.subject;
  o.frames = a.gt.frames;
  o.frames_dropped = a.frames_dropped;
  o.gt_frames = a.gt_frames_in;
  o.pred_frames = a.pred_frames_in;
  o.gt_stride = a.gt_stride;
  o.pred_source = item.pred_source;
  o.score = metrics::score_sequence(pred, gt, s);
  return o;
}

}  // namespace

EvalOutcome evaluate(const std::vector<EvalItem>& items, const metrics::ScoreSettings& settings,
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
        out.sequences[i] = score_one(items[i], settings, opt, bufs);
      } catch (...) {
        errors[i] = std::current_exception();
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

  std::vector<metrics::SequenceScore> scores;
  scores.reserve(out.sequences.size());
  for (const auto& s : out.sequences) scores.push_back(s.score);
  out.summary = metrics::aggregate(scores, settings.metrics);
  int64_t stride = out.sequences.empty() ? 1 : out.sequences.front().gt_stride;
  out.alignment_policy = (stride > 1 ? "gt[::" + std::to_string(stride) + "]" : std::string("gt as is")) +
                         ", then both truncated to the shorter";
  for (const auto& s : out.sequences)
    if (s.frames_dropped > 2)
      out.warnings.push_back(s.id + ": " + std::to_string(s.frames_dropped) + " frames dropped by alignment (gt " +
                             std::to_string(s.gt_frames) + " frames, pred " + std::to_string(s.pred_frames) + ")");
  return out;
}

nlohmann::json region_json(const Region& r) {
  nlohmann::json j;
  j["name"] = r.name;
  j["size"] = r.indices.size();
  j["sha256"] = r.sha256();
  j["deduplicated_from"] = r.original_size;
  j["source"] = r.source;
  return j;
}

nlohmann::json result_json(const EvalOutcome& out, const Provenance& prov) {
  nlohmann::json j;
  j["lipbench"] = {{"version", kVersion}, {"command", prov.command}};
  j["data"] = prov.data;
  j["pred"] = prov.pred;
  nlohmann::json metrics = nlohmann::json::object();
  for (const auto& name : out.metrics) {
    const metrics::MetricInfo& info = metrics::metric_info(name);
    nlohmann::json m;
    auto it = out.summary.find(name);
    m["value"] = it != out.summary.end() ? nlohmann::json(it->second) : nlohmann::json(nullptr);
    m["unit"] = info.unit;
    m["dialect"] = info.dialect;
    m["aggregation"] = info.aggregation;
    m["better"] = info.better;
    m["description"] = info.description;
    auto rk = prov.metric_region.find(name);
    if (rk != prov.metric_region.end() && prov.regions.contains(rk->second)) m["region"] = prov.regions[rk->second];
    if (info.region == "lip_pair") m["lip_distance"] = prov.lip_source;
    m["alignment"] = out.alignment_policy;
    metrics[name] = m;
  }
  j["metrics"] = metrics;
  nlohmann::json seqs = nlohmann::json::array();
  for (const auto& s : out.sequences) {
    nlohmann::json q;
    q["id"] = s.id;
    q["subject"] = s.subject;
    q["frames"] = s.frames;
    q["frames_dropped"] = s.frames_dropped;
    q["gt_frames"] = s.gt_frames;
    q["pred_frames"] = s.pred_frames;
    q["pred_file"] = s.pred_source;
    nlohmann::json mv = nlohmann::json::object();
    for (const auto& name : out.metrics) {
      auto it = s.score.values.find(name);
      if (it != s.score.values.end()) mv[name] = it->second;
    }
    q["metrics"] = mv;
    seqs.push_back(q);
  }
  j["sequences"] = seqs;
  j["warnings"] = out.warnings;
  return j;
}

}  // namespace lipbench::reports
