// The runner's maths kernels (runner/kernels.hpp) at the shapes of the full-size Imitator
// (wav2vec 2.0 base: hidden 768, FFN 3072, 12 heads; feature extractor 7 convs of 512), next to
// one plain cblas_sgemm call per shape: the same OpenBLAS, single-threaded, without the runner's
// fixed 384-column chunks, i.e. what the chunking and threading cost or gain.
//
//   cmake -S . -B build-bench -DLIPBENCH_BENCH=ON && cmake --build build-bench --target lipbench_bench_runner
//   build-bench/bin/lipbench_bench_runner --benchmark_filter=gemm
//
// The ratio to the machine's ceiling is BM_cblas_sgemm/2048/2048/2048 (one thread) × threads;
// bench/run_benchmarks.sh prints it. OpenBLAS is loaded lazily on the first product (lazy/) and
// kept at one thread, exactly as in the runner and its tests; set_kernel_threads picks the thread
// count of the runner's own (OpenMP) split.
#include <cblas.h>

#include <vector>

#include "bench/bench_inputs.hpp"
#include "runner/kernels.hpp"

namespace rk = lipbench::runner;
using lipbench::bench::normal_floats;
using lipbench::bench::report_flops;
using lipbench::bench::timed_loop;
using lipbench::bench::wall_time;

namespace {

int arg(const benchmark::State& state, int i) { return static_cast<int>(state.range(i)); }

/// The threads counter lets the summary scale the one-thread ceiling.
void use_threads(benchmark::State& state, int threads) {
  rk::set_kernel_threads(threads);
  state.counters["threads"] = threads;
}

// C (M×N) = A (M×K) · Bᵀ, B: N×K — a Linear layer y = x · Wᵀ with x: T×K, W: [N, K].
// Args: M, N, K, threads.
void BM_gemm_abt(benchmark::State& state) {
  const int M = arg(state, 0), N = arg(state, 1), K = arg(state, 2);
  use_threads(state, arg(state, 3));
  const auto A = normal_floats(size_t(M) * K, 1), B = normal_floats(size_t(N) * K, 2, 0.05f);
  std::vector<float> C(size_t(M) * N);
  timed_loop(state, C.data(), [&] {
    rk::gemm_abt(M, N, K, A.data(), K, B.data(), K, C.data(), N);
  });
  report_flops(state, 2.0 * M * N * K);
  rk::set_kernel_threads(1);
}

// C (M×N) = A (M×K) · B (K×N). Args: M, N, K, threads.
void BM_gemm_ab(benchmark::State& state) {
  const int M = arg(state, 0), N = arg(state, 1), K = arg(state, 2);
  use_threads(state, arg(state, 3));
  const auto A = normal_floats(size_t(M) * K, 1), B = normal_floats(size_t(K) * N, 2, 0.05f);
  std::vector<float> C(size_t(M) * N);
  timed_loop(state, C.data(), [&] {
    rk::gemm_ab(M, N, K, A.data(), K, B.data(), N, C.data(), N);
  });
  report_flops(state, 2.0 * M * N * K);
  rk::set_kernel_threads(1);
}

// The same product as BM_gemm_abt in one cblas_sgemm call on one thread. Args: M, N, K.
void BM_cblas_sgemm(benchmark::State& state) {
  const int M = arg(state, 0), N = arg(state, 1), K = arg(state, 2);
  use_threads(state, 1);  // also loads OpenBLAS with its core type, as the runner does
  const auto A = normal_floats(size_t(M) * K, 1), B = normal_floats(size_t(N) * K, 2, 0.05f);
  std::vector<float> C(size_t(M) * N);
  timed_loop(state, C.data(), [&] {
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, M, N, K, 1.0f, A.data(), K, B.data(), K, 0.0f, C.data(), N);
  });
  report_flops(state, 2.0 * M * N * K);
}

// Unmasked attention of one encoder layer: q, k, v T×H. FLOPs: per head Q·Kᵀ and P·V, each
// 2·T·T·(H/heads), so 4·T²·H in all (the softmax's exp is not counted). Args: T, H, heads, threads.
void BM_attention(benchmark::State& state) {
  const int T = arg(state, 0), H = arg(state, 1), heads = arg(state, 2);
  use_threads(state, arg(state, 3));
  const auto q = normal_floats(size_t(T) * H, 1, 0.125f), k = normal_floats(size_t(T) * H, 2),
             v = normal_floats(size_t(T) * H, 3);
  std::vector<float> out(size_t(T) * H);
  timed_loop(state, out.data(), [&] {
    rk::attention(q.data(), k.data(), v.data(), T, H, heads, out.data());
  });
  report_flops(state, 4.0 * T * T * H);
  rk::set_kernel_threads(1);
}

// One Conv1d layer of the feature extractor on a time-major input (L × Cin), weights in the
// runner's order (permute_conv_weight). FLOPs 2·Lout·O·K·Cin. Args: L, Cin, O, K, stride, threads.
void BM_conv1d_valid(benchmark::State& state) {
  const int L = arg(state, 0), Cin = arg(state, 1), O = arg(state, 2), K = arg(state, 3), S = arg(state, 4);
  use_threads(state, arg(state, 5));
  const auto x = normal_floats(size_t(L) * Cin, 1);
  const auto W = normal_floats(size_t(O) * Cin * K, 2, 0.05f);  // PyTorch order [O, Cin, K]
  const std::vector<float> Wp = rk::permute_conv_weight(W.data(), O, Cin, K);
  const int Lout = rk::conv1d_out_len(L, K, S);
  std::vector<float> out(size_t(Lout) * O);
  timed_loop(state, out.data(), [&] {
    rk::conv1d_valid(x.data(), L, Cin, Wp.data(), O, K, S, out.data());
  });
  report_flops(state, 2.0 * Lout * O * K * Cin);
  rk::set_kernel_threads(1);
}

BENCHMARK(BM_gemm_abt)
    ->ArgNames({"M", "N", "K", "threads"})
    // encoder FFN in (T×768 by 3072×768) at 4 s and 20 s of audio (T = 200, 1000 frames at 50 Hz)
    ->ArgsProduct({{200, 1000}, {3072}, {768}, {1, 2}})
    // FFN out (T×3072 by 768×3072), and one 384-column chunk: a single BLAS call
    ->Args({200, 768, 3072, 1})
    ->Args({200, 768, 3072, 2})
    ->Args({200, 384, 768, 1})
    ->Apply(wall_time);
BENCHMARK(BM_gemm_ab)
    ->ArgNames({"M", "N", "K", "threads"})
    ->ArgsProduct({{200}, {3072}, {768}, {1, 2}})
    ->Apply(wall_time);
BENCHMARK(BM_cblas_sgemm)
    ->ArgNames({"M", "N", "K"})
    ->Args({200, 3072, 768})
    ->Args({1000, 3072, 768})
    ->Args({200, 768, 3072})
    ->Args({200, 384, 768})
    ->Args({2048, 2048, 2048})  // the ceiling: a large square product
    ->Apply(wall_time);
BENCHMARK(BM_attention)
    ->ArgNames({"T", "H", "heads", "threads"})
    ->ArgsProduct({{200, 1000}, {768}, {12}, {1, 2}})
    ->Apply(wall_time);
BENCHMARK(BM_conv1d_valid)
    ->ArgNames({"L", "Cin", "O", "K", "stride", "threads"})
    // layer 0 on 1 s of 16 kHz audio (→ 3199 frames), and layer 1 on that output (→ 1599)
    ->ArgsProduct({{16000}, {1}, {512}, {10}, {5}, {1, 2}})
    ->ArgsProduct({{3199}, {512}, {512}, {3}, {2}, {1, 2}})
    ->Apply(wall_time);

}  // namespace

int main(int argc, char** argv) { return lipbench::bench::run(argc, argv); }
