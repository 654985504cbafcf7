// The metric kernels behind `lipbench eval` on one VOCASET-sized sequence (T = 120 frames, 4 s at
// 30 fps; V = 5023 FLAME vertices): the per-frame error kernels, the whole one-pass scorer with
// every metric, and a memcpy of the same input bytes beside them — the memory-bandwidth ceiling
// of a kernel that has to read every frame once. DTW (Lip-Sync) is timed separately on curves of
// 120 and 600 frames (4 s and 20 s).
//
//   cmake -S . -B build-bench -DLIPBENCH_BENCH=ON && cmake --build build-bench --target lipbench_bench_metrics
//   build-bench/bin/lipbench_bench_metrics --benchmark_filter=dtw
#include <cstring>
#include <vector>

#include "bench/bench_inputs.hpp"
#include "metrics/dtw.hpp"
#include "metrics/sequence_scorer.hpp"
#include "metrics/frame_kernels.hpp"
#include "metrics/vertex_error.hpp"

namespace mx = lipbench::metrics;
using namespace lipbench::bench;  // inputs, counters, loop and settings of bench/

namespace {

/// One aligned sequence: prediction and ground truth, T×V×3 floats in meters (a template with
/// 1 mm of motion and 1 mm of error), and regions of about VOCASET's sizes (FLAME's lip region
/// has ~250 vertices, forehead ∪ eyes ~1 000; here every 20th and every 4th vertex).
struct Sequence {
  static constexpr int64_t T = 120, V = 5023;
  std::vector<float> tmpl, gt, pred;
  std::vector<double> tmpl64;  ///< tmpl widened, as Template::positions_f64 of a float32 file
  std::vector<int32_t> lips, upper;

  Sequence() : tmpl(normal_values(size_t(V) * 3, 1, 0.05f)), tmpl64(tmpl.begin(), tmpl.end()) {
    const std::vector<float> motion = normal_values(size_t(T * V) * 3, 2, 1e-3f),
                             error = normal_values(size_t(T * V) * 3, 3, 1e-3f);
    gt.resize(motion.size());
    pred.resize(motion.size());
    for (size_t i = 0; i < gt.size(); ++i) {
      gt[i] = tmpl[i % tmpl.size()] + motion[i];
      pred[i] = gt[i] + error[i];
    }
    for (int32_t v = 0; v < V; ++v) {
      if (v % 20 == 0) lips.push_back(v);
      if (v % 4 == 1) upper.push_back(v);
    }
  }
  const float* pred_frame(int64_t t) const { return pred.data() + t * V * 3; }
  const float* gt_frame(int64_t t) const { return gt.data() + t * V * 3; }
  /// Bytes every kernel here reads: both sequences once.
  static double input_bytes() { return 2.0 * T * V * 3 * sizeof(float); }
};

const Sequence& sequence() {
  static const Sequence s;
  return s;
}

// Σ|a−b| DTW of two curves; items = cells of the n×m matrix. Args: n, m.
void BM_dtw_cost(benchmark::State& state) {
  const size_t n = static_cast<size_t>(state.range(0)), m = static_cast<size_t>(state.range(1));
  const auto a = normal_values(n, 1, 5.0), b = normal_values(m, 2, 5.0);
  double c = 0;
  timed_loop(state, &c, [&] { c = mx::dtw_cost(a.data(), n, b.data(), m); });
  state.SetItemsProcessed(static_cast<int64_t>(n * m) * state.iterations());
}

// frame_error_stats over every frame (all vertices and the lips: l2_face, mve, lip_max, l2_lip).
void BM_frame_error_stats(benchmark::State& state) {
  const Sequence& s = sequence();
  std::vector<double> sq(Sequence::V);
  mx::FrameErrorStats st;
  timed_loop(state, &st, [&] {
    for (int64_t t = 0; t < Sequence::T; ++t)
      st = mx::frame_error_stats(s.pred_frame(t), s.gt_frame(t), Sequence::V, s.lips.data(), s.lips.size(), true,
                                 sq.data());
  });
  report_bytes(state, Sequence::input_bytes());
}

// The fused squared-error + velocity kernel over every frame (what the scorer runs when both the
// distance metrics and velocity_error are requested).
void BM_squared_distances_velocity(benchmark::State& state) {
  const Sequence& s = sequence();
  std::vector<double> sq(Sequence::V), prev(size_t(Sequence::V) * 3), vsq(Sequence::V);
  timed_loop(state, vsq.data(), [&] {
    for (int64_t t = 0; t < Sequence::T; ++t)
      mx::squared_distances_velocity(s.pred_frame(t), s.gt_frame(t), Sequence::V, sq.data(), prev.data(), vsq.data());
  });
  report_bytes(state, Sequence::input_bytes());
}

// The whole scorer with every metric (--metrics all), as `lipbench eval` runs it per sequence (including
// Lip-Sync's 120×120 DTW in finish()).
void BM_sequence_scorer_all(benchmark::State& state) {
  const Sequence& s = sequence();
  mx::ScoreSettings settings;
  settings.metrics = mx::parse_metric_list("all");
  settings.lips = &s.lips;
  settings.upper_face = &s.upper;
  settings.lip_pair = lipbench::LipPair{3533, 3509};
  settings.template_positions = s.tmpl64.data();
  double lip_max = 0;
  timed_loop(state, &lip_max, [&] {
    mx::SequenceScorer scorer(Sequence::T, Sequence::V, settings);
    for (int64_t t = 0; t < Sequence::T; ++t) scorer.add_frame(s.pred_frame(t), s.gt_frame(t));
    lip_max = scorer.finish().values.at("lip_max");
  });
  report_bytes(state, Sequence::input_bytes());
}

// The ceiling: copy the same bytes (prediction and ground truth) once.
void BM_memcpy_ceiling(benchmark::State& state) {
  const Sequence& s = sequence();
  std::vector<float> dst(s.gt.size() + s.pred.size());
  timed_loop(state, dst.data(), [&] {
    std::memcpy(dst.data(), s.pred.data(), s.pred.size() * sizeof(float));
    std::memcpy(dst.data() + s.pred.size(), s.gt.data(), s.gt.size() * sizeof(float));
  });
  report_bytes(state, Sequence::input_bytes());
}

BENCHMARK(BM_dtw_cost)->ArgNames({"n", "m"})->Args({120, 120})->Args({600, 600})->Apply(cpu_time);
BENCHMARK(BM_frame_error_stats)->Apply(cpu_time);
BENCHMARK(BM_squared_distances_velocity)->Apply(cpu_time);
BENCHMARK(BM_sequence_scorer_all)->Apply(cpu_time);
BENCHMARK(BM_memcpy_ceiling)->Apply(cpu_time);

}  // namespace

int main(int argc, char** argv) { return lipbench::bench::run(argc, argv); }
