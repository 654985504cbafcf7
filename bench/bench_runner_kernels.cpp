// The runner's maths kernels (runner/kernels.hpp) at the shapes of the full-size Imitator
// (wav2vec 2.0 base: hidden 768, FFN 3072, 12 heads; feature extractor 7 convs of 512), next to
// one plain cblas_sgemm call per shape: the same OpenBLAS, single-threaded, without the runner's
// fixed 384-column chunks, i.e. what the chunking and threading cost or gain.
//
//   cmake -S . -B build-bench -DLIPBENCH_BENCH=ON && cmake --build build-bench --target lipbench_bench_runner
//   build-bench/bin/lipbench_bench_runner --benchmark_filter=gemm
//
// The ratio to the machine's ceiling is BM_gemm/cblas_sgemm/M:2048/N:2048/K:2048 (one thread)
// × threads; bench/run_benchmarks.sh prints it. OpenBLAS is loaded lazily on the first product
// (lazy/) and kept at one thread, exactly as in the runner and its tests; set_kernel_threads picks
// the thread count of the runner's own (OpenMP) split.
#include <cblas.h>

#include <vector>

#include "bench/bench_inputs.hpp"
#include "runner/kernels.hpp"

namespace rk = lipbench::runner;
using namespace lipbench::bench;  // inputs, counters, loop and settings of bench/

namespace {

int arg(const benchmark::State& state, int i) { return static_cast<int>(state.range(i)); }

/// The threads counter lets the summary scale the one-thread ceiling.
void use_threads(benchmark::State& state, int threads) {
  rk::set_kernel_threads(threads);
  state.counters["threads"] = threads;
}

enum class Product {
  kGemmAbt,  ///< runner::gemm_abt: C (M×N) = A (M×K) · Bᵀ, B: N×K — a Linear layer x · Wᵀ, W [N, K]
  kGemmAb,   ///< runner::gemm_ab: C (M×N) = A (M×K) · B (K×N)
  kCblas,    ///< the gemm_abt product in one cblas_sgemm call, one thread (no column chunks)
};

// One matrix product of 2·M·N·K FLOPs. Args: M, N, K[, threads] (kCblas: always one thread).
void BM_gemm(benchmark::State& state, Product which) {
  const int M = arg(state, 0), N = arg(state, 1), K = arg(state, 2);
  use_threads(state, which == Product::kCblas ? 1 : arg(state, 3));  // also loads OpenBLAS
  const auto A = normal_values(size_t(M) * K, 1), B = normal_values(size_t(N) * K, 2, 0.05f);
  std::vector<float> C(size_t(M) * N);
  timed_loop(state, C.data(), [&] {
    switch (which) {
      case Product::kGemmAbt: rk::gemm_abt(M, N, K, A.data(), K, B.data(), K, C.data(), N); break;
      case Product::kGemmAb: rk::gemm_ab(M, N, K, A.data(), K, B.data(), N, C.data(), N); break;
      case Product::kCblas:
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, M, N, K, 1.0f, A.data(), K, B.data(), K, 0.0f, C.data(),
                    N);
        break;
    }
  });
  report_flops(state, 2.0 * M * N * K);
  rk::set_kernel_threads(1);
}

// Unmasked attention of one encoder layer: q, k, v T×H. FLOPs: per head Q·Kᵀ and P·V, each
// 2·T·T·(H/heads), so 4·T²·H in all (the softmax's exp is not counted). Args: T, H, heads, threads.
void BM_attention(benchmark::State& state) {
  const int T = arg(state, 0), H = arg(state, 1), heads = arg(state, 2);
  use_threads(state, arg(state, 3));
  const auto q = normal_values(size_t(T) * H, 1, 0.125f), k = normal_values(size_t(T) * H, 2),
             v = normal_values(size_t(T) * H, 3);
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
  const auto x = normal_values(size_t(L) * Cin, 1);
  const auto W = normal_values(size_t(O) * Cin * K, 2, 0.05f);  // PyTorch order [O, Cin, K]
  const std::vector<float> Wp = rk::permute_conv_weight(W.data(), O, Cin, K);
  const int Lout = rk::conv1d_out_len(L, K, S);
  std::vector<float> out(size_t(Lout) * O);
  timed_loop(state, out.data(), [&] {
    rk::conv1d_valid(x.data(), L, Cin, Wp.data(), O, K, S, out.data());
  });
  report_flops(state, 2.0 * Lout * O * K * Cin);
  rk::set_kernel_threads(1);
}

BENCHMARK_CAPTURE(BM_gemm, gemm_abt, Product::kGemmAbt)
    ->ArgNames({"M", "N", "K", "threads"})
    // encoder FFN in (T×768 by 3072×768) at 4 s and 20 s of audio (T = 200, 1000 frames at 50 Hz)
    ->ArgsProduct({{200, 1000}, {3072}, {768}, {1, 2}})
    // FFN out (T×3072 by 768×3072), and one 384-column chunk: a single BLAS call
    ->Args({200, 768, 3072, 1})
    ->Args({200, 768, 3072, 2})
    ->Args({200, 384, 768, 1})
    ->Apply(wall_time);
BENCHMARK_CAPTURE(BM_gemm, gemm_ab, Product::kGemmAb)
    ->ArgNames({"M", "N", "K", "threads"})
    ->ArgsProduct({{200}, {3072}, {768}, {1, 2}})
    ->Apply(wall_time);
BENCHMARK_CAPTURE(BM_gemm, cblas_sgemm, Product::kCblas)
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
