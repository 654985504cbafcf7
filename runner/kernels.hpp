#pragma once
/// \file kernels.hpp
/// The runner's tensor kernels on row-major float32 buffers (no framework). Sequences are stored
/// time-major: a (T, C) buffer holds frame t's C channels at [t·C, (t+1)·C). Weights are in
/// PyTorch order ([out, in] for Linear, [out, in, k] for Conv1d). Large products go through
/// OpenBLAS (cblas_sgemm); element-wise work is split over threads by rows, so every output
/// element is computed the same way for any thread count (bit-identical results).
#include <cstddef>
#include <utility>
#include <vector>

// alloc_floats, free_floats, cached_block_bytes, release_cached_blocks and FloatBuffer, declared
// here before the block pool had its own file: every caller of kernels.hpp still sees them.
#include "runner/block_pool.hpp"

namespace lipbench::runner {

/// Threads for the element-wise kernels and OpenBLAS (≥ 1).
void set_kernel_threads(int n);
int kernel_threads() noexcept;

/// C (M×N, ldc) = A (M×K, lda) · Bᵀ where B is N×K (ldb) [+ C when accumulate].
void gemm_abt(int M, int N, int K, const float* A, int lda, const float* B, int ldb, float* C, int ldc,
              bool accumulate = false);
/// C (M×N, ldc) = A (M×K, lda) · B (K×N, ldb).
void gemm_ab(int M, int N, int K, const float* A, int lda, const float* B, int ldb, float* C, int ldc);

/// y (T×out) = x (T×in) · Wᵀ + b;  W: [out, in], b: [out] or nullptr.
void linear(const float* x, int T, int in, const float* W, const float* b, int out, float* y);

/// Weights [O, Cin, K] → [O, K·Cin] (k major, input channel minor), the order in which a
/// time-major input window is contiguous.
std::vector<float> permute_conv_weight(const float* W, int O, int Cin, int K);
/// The same into p (O·K·Cin floats), e.g. a FloatBuffer (no zero-fill pass over fresh memory).
void permute_conv_weight(const float* W, int O, int Cin, int K, float* p);
/// Conv1d without padding or bias on a time-major input x (L × Cin): out (Lout × O),
/// Lout = (L − K) / stride + 1. Wp from permute_conv_weight. Zero-copy: the input windows are a
/// strided matrix (lda = stride·Cin).
void conv1d_valid(const float* x, int L, int Cin, const float* Wp, int O, int K, int stride, float* out);
/// Output length of conv1d_valid, 0 when L < K.
int conv1d_out_len(int L, int K, int stride) noexcept;

/// Grouped Conv1d with zero padding `pad` on both sides and bias: x (T × C) → out (Tout × C) with
/// Tout = T + 2·pad − K + 1, then the first `keep` ≤ Tout frames are written. W: [C, C/groups, K]
/// as PyTorch stores it, used in place; tap_scale (K values, or nullptr for 1) multiplies tap k of
/// every weight: weight norm over dim 2, W = v · g[k]/‖v[:,:,k]‖, without a folded copy.
void conv1d_grouped_same(const float* x, int T, int C, const float* W, const float* tap_scale, const float* bias,
                         int K, int groups, int pad, int keep, float* out);

/// The wav2vec 2.0 feature extractor: Conv1d layers without bias, GroupNorm (one group per
/// channel) after layer 0, GELU after every layer.
struct ConvStack {
  std::vector<const float*> weights;  ///< per layer, from permute_conv_weight
  std::vector<int> dims, kernels, strides;
  const float *gn_gamma = nullptr, *gn_beta = nullptr;
  float eps = 1e-5f;
};
/// Output frames of the stack for n input samples (0 when too short).
int conv_stack_frames(const ConvStack& s, long long n) noexcept;
/// Runs the stack on x (n samples, one channel) into out (frames × dims.back()), in fixed chunks
/// of output frames so that memory is O(chunk) per thread plus the output, not O(n · dims[0]):
/// the GroupNorm statistics come from a first pass over layer 0 in fixed blocks (exact mean and
/// M2 per block, combined in order), then every chunk runs all layers on its own receptive field.
/// Chunks do not depend on the thread count, so the result is bit-identical for any count.
void conv_feature_extractor(const float* x, long long n, const ConvStack& s, float* out);

/// GroupNorm with one group per channel (each channel normalised over time), affine, in place.
void group_norm_per_channel(float* x, int T, int C, const float* gamma, const float* beta, float eps);
/// LayerNorm over each row of x (T × C): out may equal x.
void layer_norm_rows(const float* x, int T, int C, const float* gamma, const float* beta, float eps, float* out);
/// Exact GELU, 0.5·x·(1 + erf(x/√2)), in place.
void gelu(float* x, size_t n);
void relu(float* x, size_t n);
/// Index of the first span (pointer, count) holding a NaN or ±Inf, or −1; spans are scanned in
/// parallel pieces (the model check at load reads every weight).
long long first_nonfinite_span(const std::vector<std::pair<const float*, size_t>>& spans);
void leaky_relu(float* x, size_t n, float slope);
/// x += y
void add_inplace(float* x, const float* y, size_t n);

/// Linear interpolation along time with align_corners=True: x (Tin × C) → y (Tout × C).
void interpolate_linear(const float* x, int Tin, int C, int Tout, float* y);

/// Unmasked multi-head attention: q, k, v (T × H, heads of H/heads columns; q already scaled)
/// → out (T × H). Query rows are processed in blocks, so memory is O(block · T), not O(T²).
void attention(const float* q, const float* k, const float* v, int T, int H, int heads, float* out);

/// Softmax of a row in place (max subtracted).
void softmax_row(float* x, int n);

}  // namespace lipbench::runner
