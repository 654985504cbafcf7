#include "runner/kernels.hpp"

#include <cblas.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <utility>

#include "runner/blas_threads.hpp"

namespace lipbench::runner {
// The element-wise loops are compiled twice, for AVX2 and the x86-64 baseline, and the loader
// picks one (GCC function multiversioning). No FMA in either, so both clones do the same float
// operations in the same order: the result does not depend on which one runs.
#if defined(__x86_64__) && !defined(__SANITIZE_ADDRESS__)
#define LIPBENCH_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define LIPBENCH_CLONES
#endif

namespace {
int g_threads = 1;
// OpenBLAS stays single-threaded from the start (see set_kernel_threads): lipbench loads it on
// first use and sets 1 thread right then (lazy/openblas_loaded.cpp), so that commands that never
// multiply matrices do not load it at all.
}  // namespace

// Determinism: OpenBLAS's own threading gives results that depend on the thread count, so it is
// kept single-threaded and a product is split into fixed column chunks (the same chunks for any
// thread count); threads only decide who computes which chunk.

void set_kernel_threads(int n) {
  choose_openblas_core();
  omp_set_max_active_levels(1);  // kernels called inside a parallel chunk loop run serially
  keep_openblas_single_threaded();
  g_threads = std::max(1, n);
}

int kernel_threads() noexcept { return g_threads; }

namespace {
// Element-wise work below this many floats runs on the calling thread (waking a team costs more).
constexpr double kParallelElems = 32768;
constexpr int kChunk = 384;  // output columns per chunk
constexpr double kParallelFlops = 2e5;
}  // namespace

namespace {
// Set by conv_feature_extractor on each of its threads: every product there belongs to one chunk
// computed by one thread, so it is one BLAS call (A packed once), not a split into column chunks.
thread_local bool t_whole_products = false;
}  // namespace

void gemm_abt(int M, int N, int K, const float* A, int lda, const float* B, int ldb, float* C, int ldc,
              bool accumulate) {
  if (M <= 0 || N <= 0) return;
  if (t_whole_products) {
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, M, N, K, 1.0f, A, lda, B, ldb, accumulate ? 1.0f : 0.0f, C, ldc);
    return;
  }
  const int chunks = (N + kChunk - 1) / kChunk;
  const float beta = accumulate ? 1.0f : 0.0f;
  const bool par = g_threads > 1 && chunks > 1 && double(M) * N * K > kParallelFlops;
#pragma omp parallel for num_threads(g_threads) schedule(static) if (par)
  for (int c = 0; c < chunks; ++c) {
    const int n0 = c * kChunk, n = std::min(kChunk, N - n0);
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, M, n, K, 1.0f, A, lda, B + static_cast<size_t>(n0) * ldb, ldb,
                beta, C + n0, ldc);
  }
}

void gemm_ab(int M, int N, int K, const float* A, int lda, const float* B, int ldb, float* C, int ldc) {
  if (M <= 0 || N <= 0) return;
  const int chunks = (N + kChunk - 1) / kChunk;
  const bool par = g_threads > 1 && chunks > 1 && double(M) * N * K > kParallelFlops;
#pragma omp parallel for num_threads(g_threads) schedule(static) if (par)
  for (int c = 0; c < chunks; ++c) {
    const int n0 = c * kChunk, n = std::min(kChunk, N - n0);
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, M, n, K, 1.0f, A, lda, B + n0, ldb, 0.0f, C + n0, ldc);
  }
}

void linear(const float* x, int T, int in, const float* W, const float* b, int out, float* y) {
  if (T <= 0) return;
  if (b) {
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(T) * out > kParallelElems)
    for (int t = 0; t < T; ++t) std::memcpy(y + static_cast<size_t>(t) * out, b, sizeof(float) * static_cast<size_t>(out));
  }
  gemm_abt(T, out, in, x, in, W, in, y, out, b != nullptr);
}

void permute_conv_weight(const float* W, int O, int Cin, int K, float* p) {
  // Runs at load, on fresh memory: the kernel's page zeroing is split between the threads too.
#pragma omp parallel for num_threads(g_threads) schedule(static) if (g_threads > 1 && double(O) * Cin * K > kParallelElems)
  // Written in order (the reads of one output channel, Cin·K floats, stay in the L1 cache).
  for (int o = 0; o < O; ++o)
    for (int k = 0; k < K; ++k) {
      const float* w = W + static_cast<size_t>(o) * Cin * K + k;
      float* d = p + (static_cast<size_t>(o) * K + k) * Cin;
      for (int i = 0; i < Cin; ++i) d[i] = w[static_cast<size_t>(i) * K];
    }
}

std::vector<float> permute_conv_weight(const float* W, int O, int Cin, int K) {
  std::vector<float> p(static_cast<size_t>(O) * K * Cin);
  permute_conv_weight(W, O, Cin, K, p.data());
  return p;
}

int conv1d_out_len(int L, int K, int stride) noexcept { return L < K ? 0 : (L - K) / stride + 1; }

namespace {
// Rows [t0, t1) of the one-input-channel convolution: y[t, o] = Σ_k x[t·stride + k] · wt[k, o],
// summed in k order from 0 (the same float operations in either clone, any blocking). Blocks of 64
// output channels stay in eight 8-lane accumulators across the K taps.
LIPBENCH_CLONES void conv_one_channel_rows(const float* x, int t0, int t1, int stride, const float* wt, int K, int O,
                                           float* out) {
  typedef float v8 __attribute__((vector_size(32)));
  constexpr int kBlock = 64;
  for (int t = t0; t < t1; ++t) {
    const float* xt = x + static_cast<size_t>(t) * stride;
    float* y = out + static_cast<size_t>(t) * O;
    int o0 = 0;
    for (; o0 + kBlock <= O; o0 += kBlock) {
      v8 acc[kBlock / 8];
      for (auto& a : acc) a = v8{} ;
      for (int k = 0; k < K; ++k) {
        const float xv = xt[k];
        const v8 xb = {xv, xv, xv, xv, xv, xv, xv, xv};
        const float* w = wt + static_cast<size_t>(k) * O + o0;
        for (int j = 0; j < kBlock / 8; ++j) {
          v8 wv;
          std::memcpy(&wv, w + 8 * j, sizeof wv);
          acc[j] += xb * wv;
        }
      }
      std::memcpy(y + o0, acc, sizeof acc);
    }
    for (; o0 < O; ++o0) {
      float a = 0.0f;
      for (int k = 0; k < K; ++k) a += xt[k] * wt[static_cast<size_t>(k) * O + o0];
      y[o0] = a;
    }
  }
}
}  // namespace

void conv1d_valid(const float* x, int L, int Cin, const float* Wp, int O, int K, int stride, float* out) {
  const int Lout = conv1d_out_len(L, K, stride);
  const int row = K * Cin;
  if (stride >= K) {  // windows do not overlap: the input itself is the (strided) im2col matrix
    gemm_abt(Lout, O, row, x, stride * Cin, Wp, row, out, O);
    return;
  }
  // A time-major window is contiguous (K·Cin floats starting at t·stride·Cin); BLAS does not
  // accept overlapping rows (lda < K·Cin), so blocks of windows are copied out.
  if (Cin == 1) {
    // The first layer (one input channel, K taps): out[t, :] = Σ_k x[t·stride + k] · W[:, k],
    // vectorised over the output channels (a K = 10 product is all packing overhead in BLAS).
    std::vector<float> wt(static_cast<size_t>(K) * O);
    for (int o = 0; o < O; ++o)
      for (int k = 0; k < K; ++k) wt[static_cast<size_t>(k) * O + o] = Wp[static_cast<size_t>(o) * K + k];
    constexpr int kRowsPerTask = 64;
    const int tasks = (Lout + kRowsPerTask - 1) / kRowsPerTask;
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(Lout) * O * K > kParallelFlops)
    for (int b = 0; b < tasks; ++b)
      conv_one_channel_rows(x, b * kRowsPerTask, std::min(Lout, (b + 1) * kRowsPerTask), stride, wt.data(), K, O, out);
    return;
  }
  constexpr int kRows = 1024;
  // One grow-only im2col buffer per thread: the feature extractor calls this for every chunk and
  // layer, and faulting in fresh memory can cost more than the copy itself (bench/first_touch.cpp;
  // the measured figures are in bench/RESULTS.md, section "Machine notes").
  // (A plain pointer: inside the parallel copy below, the name of a thread_local would mean each
  // worker's own buffer.)
  thread_local FloatBuffer col_buffer;
  col_buffer.reserve_uninit(static_cast<size_t>(std::min(kRows, Lout)) * row);
  float* const col = col_buffer.data();
  for (int t0 = 0; t0 < Lout; t0 += kRows) {
    const int rows = std::min(kRows, Lout - t0);
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(rows) * row > kParallelElems)
    for (int r = 0; r < rows; ++r)
      std::memcpy(col + static_cast<size_t>(r) * row, x + static_cast<size_t>(t0 + r) * stride * Cin,
                  sizeof(float) * static_cast<size_t>(row));
    gemm_abt(rows, O, row, col, row, Wp, row, out + static_cast<size_t>(t0) * O, O);
  }
}

void conv1d_grouped_same(const float* x, int T, int C, const float* W, const float* tap_scale, const float* bias,
                         int K, int groups, int pad, int keep, float* out) {
  const int cg = C / groups;
  const int Tp = T + 2 * pad;
  // Per group: the group's channels transposed to channel-major and zero-padded, xg[i][t] =
  // x[t − pad, g·cg + i], so that a window of one channel is contiguous; then per block of output
  // frames an im2col matrix Col[t, i·K + k] = xg[i][t + k] · scale[k] against W_g as stored
  // ([cg, cg·K], PyTorch's order): the weights are used in place, weight norm's g/‖v‖ per tap
  // is applied to the input. One group per thread at a time (a group's product is narrow: cg
  // columns), so a group is computed the same way for any thread count.
  constexpr int kBlock = 128;
  const int row = K * cg;
#pragma omp parallel num_threads(g_threads) if (g_threads > 1 && groups > 1 && double(keep) * C * row > kParallelFlops)
  {
    FloatBuffer col(static_cast<size_t>(std::min(kBlock, keep)) * row), xg(static_cast<size_t>(cg) * Tp);
    std::vector<float> ones;
    const float* sc = tap_scale;
    if (!sc) {
      ones.assign(static_cast<size_t>(K), 1.0f);
      sc = ones.data();
    }
#pragma omp for schedule(static)
    for (int g = 0; g < groups; ++g) {
      for (int i = 0; i < cg; ++i) {
        float* r = xg.data() + static_cast<size_t>(i) * Tp;
        for (int t = 0; t < pad; ++t) r[t] = 0.0f;
        for (int t = 0; t < T; ++t) r[pad + t] = x[static_cast<size_t>(t) * C + g * cg + i];
        for (int t = pad + T; t < Tp; ++t) r[t] = 0.0f;
      }
      for (int t = 0; t < keep; ++t)
        std::memcpy(out + static_cast<size_t>(t) * C + g * cg, bias + g * cg, sizeof(float) * static_cast<size_t>(cg));
      for (int t0 = 0; t0 < keep; t0 += kBlock) {
        const int rows = std::min(kBlock, keep - t0);
        for (int r = 0; r < rows; ++r) {
          float* dst = col.data() + static_cast<size_t>(r) * row;
          for (int i = 0; i < cg; ++i) {
            const float* src = xg.data() + static_cast<size_t>(i) * Tp + t0 + r;
            float* d = dst + static_cast<size_t>(i) * K;
            for (int k = 0; k < K; ++k) d[k] = src[k] * sc[k];
          }
        }
        gemm_abt(rows, cg, row, col.data(), row, W + static_cast<size_t>(g) * cg * row, row,
                 out + static_cast<size_t>(t0) * C + g * cg, C, true);
      }
    }
  }
}

int conv_stack_frames(const ConvStack& s, long long n) noexcept {
  long long L = n;
  for (size_t l = 0; l < s.kernels.size(); ++l) L = L < s.kernels[l] ? 0 : (L - s.kernels[l]) / s.strides[l] + 1;
  return L > (1LL << 30) ? 0 : static_cast<int>(L);
}

namespace {
// Output frames of the last layer per chunk (at wav2vec 2.0's strides a chunk of 16 frames reads
// 5 440 samples and holds at most 1 039 × 512 floats of layer 0: 2 MB, cache-sized), and layer-0
// frames per block of the GroupNorm statistics pass. Fixed: the result must not depend on threads.
constexpr int kStackChunk = 16;
constexpr int kStatsBlock = 2048;
}  // namespace

void conv_feature_extractor(const float* x, long long n, const ConvStack& s, float* out) {
  const size_t NL = s.dims.size();
  const int T = conv_stack_frames(s, n);
  if (T <= 0 || NL == 0) return;
  const int C0 = s.dims[0], K0 = s.kernels[0], S0 = s.strides[0];
  const long long L0 = (n - K0) / S0 + 1;

  // Pass 1: per-channel mean and M2 of layer 0's output, exact within fixed blocks (two passes
  // over the block in double), combined in block order (Chan et al.), independent of threads.
  const long long nblocks = (L0 + kStatsBlock - 1) / kStatsBlock;
  std::vector<double> bmean(static_cast<size_t>(nblocks) * C0), bm2(static_cast<size_t>(nblocks) * C0);
  const bool par = g_threads > 1 && (nblocks > 1 || T > kStackChunk);
#pragma omp parallel num_threads(g_threads) if (par)
  {
    FloatBuffer y(static_cast<size_t>(kStatsBlock) * C0);
#pragma omp for schedule(dynamic, 1)
    for (long long b = 0; b < nblocks; ++b) {
      const long long t0 = b * kStatsBlock;
      const int rows = static_cast<int>(std::min<long long>(kStatsBlock, L0 - t0));
      conv1d_valid(x + t0 * S0, (rows - 1) * S0 + K0, 1, s.weights[0], C0, K0, S0, y.data());
      double* m = bmean.data() + static_cast<size_t>(b) * C0;
      double* m2 = bm2.data() + static_cast<size_t>(b) * C0;
      for (int c = 0; c < C0; ++c) m[c] = m2[c] = 0.0;
      for (int t = 0; t < rows; ++t) {
        const float* r = y.data() + static_cast<size_t>(t) * C0;
        for (int c = 0; c < C0; ++c) m[c] += r[c];
      }
      for (int c = 0; c < C0; ++c) m[c] /= rows;
      for (int t = 0; t < rows; ++t) {
        const float* r = y.data() + static_cast<size_t>(t) * C0;
        for (int c = 0; c < C0; ++c) {
          const double d = r[c] - m[c];
          m2[c] += d * d;
        }
      }
    }
  }
  std::vector<float> scale(static_cast<size_t>(C0)), shift(static_cast<size_t>(C0));
  for (int c = 0; c < C0; ++c) {
    double cnt = 0, mean = 0, m2 = 0;
    for (long long b = 0; b < nblocks; ++b) {
      const double nb = static_cast<double>(std::min<long long>(kStatsBlock, L0 - b * kStatsBlock));
      const double mb = bmean[static_cast<size_t>(b) * C0 + c], m2b = bm2[static_cast<size_t>(b) * C0 + c];
      const double tot = cnt + nb, d = mb - mean;
      mean += d * nb / tot;
      m2 += m2b + d * d * cnt * nb / tot;
      cnt = tot;
    }
    const double inv = 1.0 / std::sqrt(m2 / cnt + static_cast<double>(s.eps));
    scale[static_cast<size_t>(c)] = static_cast<float>(s.gn_gamma[c] * inv);
    shift[static_cast<size_t>(c)] = static_cast<float>(s.gn_beta[c] - s.gn_gamma[c] * inv * mean);
  }

  // Pass 2: each chunk of output frames [a, a + F) runs every layer on its receptive field:
  // layer l's output frames [p_l, p_l + n_l) need layer l−1's [p_l·s_l, (n_l − 1)·s_l + k_l).
  const int nchunks = (T + kStackChunk - 1) / kStackChunk;
  const int Clast = s.dims.back();
#pragma omp parallel num_threads(g_threads) if (par)
  {
    std::vector<FloatBuffer> buf(NL);
    t_whole_products = true;
#pragma omp for schedule(dynamic, 1)
    for (int ch = 0; ch < nchunks; ++ch) {
      const int a = ch * kStackChunk, F = std::min(kStackChunk, T - a);
      std::vector<long long> p(NL), len(NL);
      p[NL - 1] = a;
      len[NL - 1] = F;
      for (size_t l = NL - 1; l > 0; --l) {
        p[l - 1] = p[l] * s.strides[l];
        len[l - 1] = (len[l] - 1) * s.strides[l] + s.kernels[l];
      }
      const long long in0 = p[0] * S0, inlen = (len[0] - 1) * S0 + K0;
      const float* src = x + in0;
      int L = static_cast<int>(inlen), cin = 1;
      for (size_t l = 0; l < NL; ++l) {
        const int Lout = static_cast<int>(len[l]), C = s.dims[l];
        float* dst;
        if (l + 1 == NL) {
          dst = out + static_cast<size_t>(a) * Clast;
        } else {
          buf[l].reserve_uninit(static_cast<size_t>(Lout) * C);
          dst = buf[l].data();
        }
        conv1d_valid(src, L, cin, s.weights[l], C, s.kernels[l], s.strides[l], dst);
        if (l == 0) {
          for (int t = 0; t < Lout; ++t) {
            float* r = dst + static_cast<size_t>(t) * C;
            for (int c = 0; c < C; ++c) r[c] = r[c] * scale[static_cast<size_t>(c)] + shift[static_cast<size_t>(c)];
          }
        }
        gelu(dst, static_cast<size_t>(Lout) * C);
        src = dst;
        L = Lout;
        cin = C;
      }
    }
    t_whole_products = false;
  }
}

void group_norm_per_channel(float* x, int T, int C, const float* gamma, const float* beta, float eps) {
  std::vector<double> mean(static_cast<size_t>(C), 0.0), var(static_cast<size_t>(C), 0.0);
  for (int t = 0; t < T; ++t) {
    const float* row = x + static_cast<size_t>(t) * C;
    for (int c = 0; c < C; ++c) mean[static_cast<size_t>(c)] += row[c];
  }
  for (double& m : mean) m /= T;
  for (int t = 0; t < T; ++t) {
    const float* row = x + static_cast<size_t>(t) * C;
    for (int c = 0; c < C; ++c) {
      const double d = row[c] - mean[static_cast<size_t>(c)];
      var[static_cast<size_t>(c)] += d * d;
    }
  }
  std::vector<float> scale(static_cast<size_t>(C)), shift(static_cast<size_t>(C));
  for (int c = 0; c < C; ++c) {
    const double inv = 1.0 / std::sqrt(var[static_cast<size_t>(c)] / T + static_cast<double>(eps));
    scale[static_cast<size_t>(c)] = static_cast<float>(gamma[c] * inv);
    shift[static_cast<size_t>(c)] = static_cast<float>(beta[c] - gamma[c] * inv * mean[static_cast<size_t>(c)]);
  }
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(T) * C > kParallelElems)
  for (int t = 0; t < T; ++t) {
    float* row = x + static_cast<size_t>(t) * C;
    for (int c = 0; c < C; ++c) row[c] = row[c] * scale[static_cast<size_t>(c)] + shift[static_cast<size_t>(c)];
  }
}

void layer_norm_rows(const float* x, int T, int C, const float* gamma, const float* beta, float eps, float* out) {
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(T) * C > kParallelElems)
  for (int t = 0; t < T; ++t) {
    const float* row = x + static_cast<size_t>(t) * C;
    float* o = out + static_cast<size_t>(t) * C;
    double s = 0;
    for (int c = 0; c < C; ++c) s += row[c];
    const double mean = s / C;
    double v = 0;
    for (int c = 0; c < C; ++c) v += (row[c] - mean) * (row[c] - mean);
    const double inv = 1.0 / std::sqrt(v / C + static_cast<double>(eps));
    for (int c = 0; c < C; ++c) o[c] = static_cast<float>((row[c] - mean) * inv) * gamma[c] + beta[c];
  }
}

namespace {

/// e^x for x ≤ 0 in float, branch-free so the GELU loop vectorises: 2^(x·log2 e) split into an
/// integer power (built in the exponent bits) and 2^f, f ∈ [−0.5, 0.5], by a degree-6 polynomial
/// (relative error < 2e-7). Arguments below −87 give 0.
inline float exp_neg(float x) {
  x = std::max(x, -87.0f);
  const float y = x * 1.44269504088896341f;
  const float n = (y + 12582912.0f) - 12582912.0f;  // round to nearest (1.5·2^23 trick; |y| < 2^22)
  const float f = y - n;
  float p = 1.5252733e-5f;
  p = p * f + 1.5403530e-4f;
  p = p * f + 1.3333558e-3f;
  p = p * f + 9.6181291e-3f;
  p = p * f + 5.5504109e-2f;
  p = p * f + 2.4022650e-1f;
  p = p * f + 6.9314718e-1f;
  p = p * f + 1.0f;
  const int32_t bits = (static_cast<int32_t>(n) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

}  // namespace

namespace {
LIPBENCH_CLONES void gelu_span(float* x, long long n) {
  // erf by Abramowitz & Stegun 7.1.26 (|error| ≤ 1.5e-7): erf(z) = 1 − (a1·t + … + a5·t⁵)·e^{−z²},
  // t = 1/(1 + p·z) for z ≥ 0, odd in z. GELU's error is then ≤ 0.75e-7·|x|.
#pragma omp simd
  for (long long i = 0; i < n; ++i) {
    const float v = x[i];
    const float z = std::fabs(v) * 0.70710678118654752f;
    const float t = 1.0f / (1.0f + 0.3275911f * z);
    float poly = 1.061405429f;
    poly = poly * t - 1.453152027f;
    poly = poly * t + 1.421413741f;
    poly = poly * t - 0.284496736f;
    poly = poly * t + 0.254829592f;
    const float e = 1.0f - poly * t * exp_neg(-z * z);
    const float erf = v < 0.0f ? -e : e;
    x[i] = 0.5f * v * (1.0f + erf);
  }
}

LIPBENCH_CLONES bool nonfinite_span(const float* p, size_t n) {
  uint32_t bad = 0;
#pragma omp simd reduction(| : bad)
  for (size_t i = 0; i < n; ++i) {
    uint32_t b;
    std::memcpy(&b, p + i, sizeof b);
    bad |= (b & 0x7f800000u) == 0x7f800000u ? 1u : 0u;
  }
  return bad != 0;
}
}  // namespace

void gelu(float* x, size_t n) {
  constexpr long long kSpan = 16384;
  const long long N = static_cast<long long>(n), spans = (N + kSpan - 1) / kSpan;
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(N) > kParallelElems)
  for (long long s = 0; s < spans; ++s) gelu_span(x + s * kSpan, std::min(kSpan, N - s * kSpan));
}

long long first_nonfinite_span(const std::vector<std::pair<const float*, size_t>>& spans) {
  // Long tensors are cut into pieces of 1 Mi floats so that both threads share the work.
  constexpr size_t kPiece = 1 << 20;
  std::vector<std::pair<size_t, size_t>> pieces;  // (span, offset)
  for (size_t i = 0; i < spans.size(); ++i)
    for (size_t o = 0; o < spans[i].second || o == 0; o += kPiece) pieces.emplace_back(i, o);
  std::vector<char> bad(pieces.size(), 0);
  const long long np = static_cast<long long>(pieces.size());
#pragma omp parallel for num_threads(g_threads) schedule(dynamic, 4) if (g_threads > 1 && np > 8)
  for (long long k = 0; k < np; ++k) {
    const auto [i, o] = pieces[static_cast<size_t>(k)];
    bad[static_cast<size_t>(k)] = nonfinite_span(spans[i].first + o, std::min(kPiece, spans[i].second - o)) ? 1 : 0;
  }
  for (size_t k = 0; k < pieces.size(); ++k)
    if (bad[k]) return static_cast<long long>(pieces[k].first);
  return -1;
}

void relu(float* x, size_t n) {
  for (size_t i = 0; i < n; ++i) x[i] = x[i] > 0.0f ? x[i] : 0.0f;
}

void leaky_relu(float* x, size_t n, float slope) {
  for (size_t i = 0; i < n; ++i) x[i] = x[i] >= 0.0f ? x[i] : x[i] * slope;
}

void add_inplace(float* x, const float* y, size_t n) {
  const long long N = static_cast<long long>(n);
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(N) > kParallelElems)
  for (long long i = 0; i < N; ++i) x[i] += y[i];
}

void interpolate_linear(const float* x, int Tin, int C, int Tout, float* y) {
  const double scale = Tout > 1 ? static_cast<double>(Tin - 1) / (Tout - 1) : 0.0;
#pragma omp parallel for num_threads(g_threads) schedule(static) if (double(Tout) * C > kParallelElems)
  for (int i = 0; i < Tout; ++i) {
    const double src = i * scale;
    int i0 = static_cast<int>(std::floor(src));
    i0 = std::min(std::max(i0, 0), Tin - 1);
    const int i1 = std::min(i0 + 1, Tin - 1);
    const float w = static_cast<float>(src - i0);
    const float* a = x + static_cast<size_t>(i0) * C;
    const float* b = x + static_cast<size_t>(i1) * C;
    float* o = y + static_cast<size_t>(i) * C;
    for (int c = 0; c < C; ++c) o[c] = (1.0f - w) * a[c] + w * b[c];
  }
}

void softmax_row(float* x, int n) {
  float m = x[0];
  for (int i = 1; i < n; ++i) m = std::max(m, x[i]);
  float s = 0.0f;
  for (int i = 0; i < n; ++i) {
    x[i] = std::exp(x[i] - m);
    s += x[i];
  }
  const float inv = 1.0f / s;
  for (int i = 0; i < n; ++i) x[i] *= inv;
}

void attention(const float* q, const float* k, const float* v, int T, int H, int heads, float* out) {
  const int hd = H / heads;
  constexpr int kBlock = 256;
  const int bt = std::min(kBlock, T);
  // One head per thread; query rows in blocks, so memory is O(block · T) per thread.
#pragma omp parallel num_threads(g_threads) if (double(T) * T * H > kParallelElems)
  {
    std::vector<float> scores(static_cast<size_t>(bt) * T);
#pragma omp for schedule(static)
    for (int h = 0; h < heads; ++h) {
      for (int t0 = 0; t0 < T; t0 += kBlock) {
        const int rows = std::min(kBlock, T - t0);
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, rows, T, hd, 1.0f, q + static_cast<size_t>(t0) * H + h * hd,
                    H, k + h * hd, H, 0.0f, scores.data(), T);
        for (int r = 0; r < rows; ++r) softmax_row(scores.data() + static_cast<size_t>(r) * T, T);
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, rows, hd, T, 1.0f, scores.data(), T, v + h * hd, H, 0.0f,
                    out + static_cast<size_t>(t0) * H + h * hd, H);
      }
    }
  }
}

}  // namespace lipbench::runner
