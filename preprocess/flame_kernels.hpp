#pragma once
/// \file flame_kernels.hpp
/// The two inner loops of the FLAME layer (preprocess/flame.cpp), with their exact arithmetic
/// spelled out, so that every vector width computes the same bits as the plain loop:
///
/// - `blend`: the blend shapes. For frames i < n, elements x < w:
///       for k = 0 … K−1 in order, where coef[i][k] ≠ 0:  dst[i][x] = dst[i][x] + coef[i][k] · dirs[k·stride + x]
///   in float32, a multiply then an add (never a fused multiply-add). A coefficient of exactly
///   zero is skipped, as the loop it replaces did; the vector paths skip a direction only when
///   it is zero for all the frames they blend together (8 at a time with AVX-512, 6 with AVX2)
///   and add 0 · d = ±0 to the others, which gives the same float unless dst is −0 (then +0). The FLAME layer never blends
///   into a −0 that matters (preprocess/flame.cpp), and the directions are finite.
/// - `skin`: linear blend skinning of V vertices in double. Per vertex v:
///       T_e = Σ_j w[j][v] · A[j][e] (e < 12, the joints in order j = 0 … 4, starting from +0),
///       p = shaped[v] + offsets[v] (float32 values widened, added in double),
///       dst[v][r] = float(T_4r·p_x + T_4r+1·p_y + T_4r+2·p_z + T_4r+3 + tr[r]) summed left to right.
///   A joint whose weight is zero adds ±0 to a sum that started at +0, which changes no value,
///   so the vector paths skip a joint for a group of vertices that all have weight zero, and the
///   entries of a joint's transform that are exactly zero (an unrotated joint's off-diagonal).
///
/// Levels (`level()`): 2 AVX-512F, 1 AVX2, 0 plain C++; `LIPBENCH_NO_AVX512` and
/// `LIPBENCH_NO_AVX2` in the environment lower it (as for the metrics kernels). The file is
/// compiled with -ffp-contract=off, so no level contracts a multiply and an add.
#include <cstdint>

namespace lipbench::preprocess::flame_kernels {

inline constexpr int kJoints = 5;

/// The CPU's level, lowered by the environment variables above (read once).
int level() noexcept;

/// The blend above for n frames, in place: dst[i] and coef[i] point at frame i's first element
/// and its coefficient of direction 0; dirs at direction 0's first element.
void blend(float* const* dst, const float* const* coef, int n, const float* dirs, int64_t stride, int64_t K, int64_t w,
           int lvl = level()) noexcept;

/// The same, each frame starting from start[i] (its first w elements; start[i] may be dst[i]) or,
/// where start[i] is null, from +0: dst[i] = start[i] + Σ_k …, no copy or zero-fill of its own.
void blend(float* const* dst, const float* const* start, const float* const* coef, int n, const float* dirs, int64_t stride,
           int64_t K, int64_t w, int lvl = level()) noexcept;

/// dst[x] = dst[x] + c · src[x] for x < n (float32, a multiply then an add): one direction of
/// the blend over a whole frame, for a frame that no other frame shares the pass with.
void axpy(float* dst, const float* src, float c, int64_t n) noexcept;

/// The skinning above: weights joint-major (kJoints × V), A the kJoints row-major 3 × 4
/// transforms (kJoints × 12), shaped/offsets/dst V × 3, tr the translation (3).
void skin(const float* weights, const double* A, const float* shaped, const float* offsets, const double* tr, int64_t V,
          float* dst, int lvl = level()) noexcept;

}  // namespace lipbench::preprocess::flame_kernels
