#include "preprocess/flame_kernels.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

#if defined(__GNUC__) && defined(__x86_64__) && !defined(LIPBENCH_NO_CLONES)
// GCC 12's AVX-512 intrinsics pass _mm512_undefined_pd() as the unused merge source, which
// -Wmaybe-uninitialized reports at the header's lines once inlined: silenced for the header only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop
#define LIPBENCH_FLAME_VECTOR 1
#endif

namespace lipbench::preprocess::flame_kernels {
namespace {

// ---- the plain loops (level 0; the AVX2 skinning is the same code compiled for AVX2) ----------

/// dst[0, w) = start[0, w), or +0 where start is null; nothing when start is dst.
inline void start_values(float* dst, const float* start, int64_t w) {
  if (start == nullptr) std::fill_n(dst, w, 0.0f);
  else if (start != dst) std::copy_n(start, w, dst);
}

/// One frame's blend: direction k by direction k, skipping zero coefficients.
inline void blend_frame(float* __restrict dst, const float* coef, const float* __restrict dirs, int64_t stride, int64_t K,
                        int64_t x0, int64_t x1) {
  for (int64_t k = 0; k < K; ++k) {
    const float c = coef[k];
    if (c == 0.0f) continue;
    const float* d = dirs + k * stride;
    for (int64_t x = x0; x < x1; ++x) dst[x] = dst[x] + c * d[x];
  }
}

void blend_plain(float* const* dst, const float* const* coef, int n, const float* dirs, int64_t stride, int64_t K,
                 int64_t w) {
  for (int i = 0; i < n; ++i) blend_frame(dst[i], coef[i], dirs, stride, K, 0, w);
}

/// Tiles of 128 vertices: the 12 transform entries summed across the tile joint by joint (a joint
/// whose weights are all zero in the tile skipped), then each vertex transformed.
__attribute__((always_inline)) inline void skin_tiles(const float* __restrict weights, const double* A,
                                                      const float* __restrict shaped, const float* __restrict offsets,
                                                      const double* tr, int64_t v_begin, int64_t V, float* __restrict dst) {
  constexpr int64_t kTile = 128;
  double T[12][kTile];
  for (int64_t v0 = v_begin; v0 < V; v0 += kTile) {
    const int64_t n = std::min(kTile, V - v0);
    for (int e = 0; e < 12; ++e)
      for (int64_t v = 0; v < n; ++v) T[e][v] = 0.0;
    for (int j = 0; j < kJoints; ++j) {
      const float* wj = weights + j * V + v0;
      bool any = false;
      for (int64_t v = 0; v < n; ++v) any |= wj[v] != 0.0f;
      if (!any) continue;
      for (int e = 0; e < 12; ++e) {
        const double a = A[j * 12 + e];
        for (int64_t v = 0; v < n; ++v) T[e][v] = T[e][v] + static_cast<double>(wj[v]) * a;
      }
    }
    for (int64_t v = 0; v < n; ++v) {
      const int64_t g = v0 + v;
      const double x = static_cast<double>(shaped[3 * g]) + static_cast<double>(offsets[3 * g]);
      const double y = static_cast<double>(shaped[3 * g + 1]) + static_cast<double>(offsets[3 * g + 1]);
      const double z = static_cast<double>(shaped[3 * g + 2]) + static_cast<double>(offsets[3 * g + 2]);
      for (int r = 0; r < 3; ++r)
        dst[3 * g + r] = static_cast<float>(T[4 * r][v] * x + T[4 * r + 1][v] * y + T[4 * r + 2][v] * z + T[4 * r + 3][v] + tr[r]);
    }
  }
}

void skin_plain(const float* weights, const double* A, const float* shaped, const float* offsets, const double* tr,
                int64_t V, float* dst) {
  skin_tiles(weights, A, shaped, offsets, tr, 0, V, dst);
}

#ifdef LIPBENCH_FLAME_VECTOR
// ---- AVX2 ------------------------------------------------------------------------------------

/// c ≠ 0 (either zero's sign) from the bits: an integer test, no float compare.
inline bool nonzero(float c) {
  uint32_t b;
  std::memcpy(&b, &c, sizeof b);
  return (b << 1) != 0;
}

/// The directions any of frames f < nf uses (a coefficient ≠ 0), listed once: rows[a] their first
/// elements, pc[NF·a + f] their coefficients (0 for f ≥ nf). Returns how many.
template <int NF>
inline int64_t list_directions(const float* const* coef, int nf, const float* dirs, int64_t stride, int64_t K, float* pc,
                               const float** rows) {
  int64_t na = 0;
  for (int64_t k = 0; k < K; ++k) {
    bool any = false;
    for (int f = 0; f < nf; ++f) any |= nonzero(coef[f][k]);
    if (!any) continue;
    for (int f = 0; f < NF; ++f) pc[na * NF + f] = f < nf ? coef[f][k] : 0.0f;
    rows[na++] = dirs + k * stride;
  }
  return na;
}

/// NF frames × 16 elements in registers through the `na` listed directions, from start[f] (or +0).
template <int NF>
__attribute__((target("avx2"), always_inline)) inline void blend_strip_avx2(float* const* dst, const float* const* start,
                                                                            const float* pc, const float* const* rows,
                                                                            int64_t na, int64_t x0) {
  __m256 acc[NF][2];
#pragma GCC unroll 6
  for (int f = 0; f < NF; ++f) {
    const float* s0 = start[f];
    acc[f][0] = s0 == nullptr ? _mm256_setzero_ps() : _mm256_loadu_ps(s0 + x0);
    acc[f][1] = s0 == nullptr ? _mm256_setzero_ps() : _mm256_loadu_ps(s0 + x0 + 8);
  }
  for (int64_t a = 0; a < na; ++a) {
    const float* d = rows[a] + x0;
    const __m256 d0 = _mm256_loadu_ps(d), d1 = _mm256_loadu_ps(d + 8);
#pragma GCC unroll 6
    for (int f = 0; f < NF; ++f) {
      const __m256 cv = _mm256_set1_ps(pc[a * NF + f]);
      acc[f][0] = _mm256_add_ps(acc[f][0], _mm256_mul_ps(d0, cv));
      acc[f][1] = _mm256_add_ps(acc[f][1], _mm256_mul_ps(d1, cv));
    }
  }
#pragma GCC unroll 6
  for (int f = 0; f < NF; ++f) {
    _mm256_storeu_ps(dst[f] + x0, acc[f][0]);
    _mm256_storeu_ps(dst[f] + x0 + 8, acc[f][1]);
  }
}

/// A group of NF frames over the whole width: the listed directions strip by strip, the last
/// w % 16 elements element by element (the same operations per element).
template <int NF>
__attribute__((target("avx2"))) void blend_group_avx2(float* const* dst, const float* const* start, const float* const* coef,
                                                      const float* dirs, int64_t stride, int64_t K, int64_t w, float* pc,
                                                      const float** rows) {
  const int64_t na = list_directions<NF>(coef, NF, dirs, stride, K, pc, rows);
  const int64_t body = w - w % 16;
  if (na > 0)
    for (int64_t x0 = 0; x0 < body; x0 += 16) blend_strip_avx2<NF>(dst, start, pc, rows, na, x0);
  for (int f = 0; f < NF; ++f) {
    if (na == 0) {
      start_values(dst[f], start[f], w);
      continue;
    }
    float* dd = dst[f];
    for (int64_t x = body; x < w; ++x) dd[x] = start[f] == nullptr ? 0.0f : start[f][x];
    blend_frame(dd, coef[f], dirs, stride, K, body, w);
  }
}

/// Groups of 6 frames (12 accumulators of the 16 registers), the rest in groups of 4, 2 and 1;
/// as blend_avx512, a listed direction is added to each frame of its group.
__attribute__((target("avx2"))) void blend_avx2(float* const* dst, const float* const* start, const float* const* coef, int n,
                                                const float* dirs, int64_t stride, int64_t K, int64_t w) {
  thread_local std::vector<float> pc;
  thread_local std::vector<const float*> rows;
  if (pc.size() < static_cast<size_t>(8 * K)) pc.resize(static_cast<size_t>(8 * K)), rows.resize(static_cast<size_t>(K));
  int i0 = 0;
  for (; i0 + 6 <= n; i0 += 6) blend_group_avx2<6>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data());
  if (i0 + 4 <= n) blend_group_avx2<4>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data()), i0 += 4;
  if (i0 + 2 <= n) blend_group_avx2<2>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data()), i0 += 2;
  if (i0 < n) blend_group_avx2<1>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data());
}

/// Which of a joint's 12 transform entries can be other than zero: 2 all, 1 the diagonal and the
/// translation (an unrotated joint: its off-diagonal entries are exactly 0), 0 the diagonal only
/// (the root of an unposed head: [I | 0]). Adding w · 0 = ±0 to a sum that started at +0 changes
/// no value (the header's rule for zero weights), so the vector paths skip the zero entries.
inline void joint_kinds(const double* A, int* kind) {
  for (int j = 0; j < kJoints; ++j) {
    const double* a = A + j * 12;
    const bool off = a[1] != 0.0 || a[2] != 0.0 || a[4] != 0.0 || a[6] != 0.0 || a[8] != 0.0 || a[9] != 0.0;
    const bool trans = a[3] != 0.0 || a[7] != 0.0 || a[11] != 0.0;
    kind[j] = off ? 2 : trans ? 1 : 0;
  }
}

/// Four vertices a step in double registers (lane l = vertex v0 + l); the coordinates gathered
/// and the results scattered element by element (values only move).
__attribute__((target("avx2"))) void skin_avx2(const float* weights, const double* A, const float* shaped,
                                               const float* offsets, const double* tr, int64_t V, float* dst) {
  int kind[kJoints];
  joint_kinds(A, kind);
  const int64_t body = V - V % 4;
  for (int64_t v0 = 0; v0 < body; v0 += 4) {
    __m256d T[12];
    for (int e = 0; e < 12; ++e) T[e] = _mm256_setzero_pd();
    for (int j = 0; j < kJoints; ++j) {
      const __m128 wf = _mm_loadu_ps(weights + j * V + v0);
      if (_mm_movemask_ps(_mm_cmpneq_ps(wf, _mm_setzero_ps())) == 0) continue;
      const __m256d wd = _mm256_cvtps_pd(wf);
      const double* a = A + j * 12;
      if (kind[j] == 2) {
#pragma GCC unroll 12
        for (int e = 0; e < 12; ++e) T[e] = _mm256_add_pd(T[e], _mm256_mul_pd(wd, _mm256_set1_pd(a[e])));
        continue;
      }
      T[0] = _mm256_add_pd(T[0], _mm256_mul_pd(wd, _mm256_set1_pd(a[0])));
      T[5] = _mm256_add_pd(T[5], _mm256_mul_pd(wd, _mm256_set1_pd(a[5])));
      T[10] = _mm256_add_pd(T[10], _mm256_mul_pd(wd, _mm256_set1_pd(a[10])));
      if (kind[j] == 1) {
        T[3] = _mm256_add_pd(T[3], _mm256_mul_pd(wd, _mm256_set1_pd(a[3])));
        T[7] = _mm256_add_pd(T[7], _mm256_mul_pd(wd, _mm256_set1_pd(a[7])));
        T[11] = _mm256_add_pd(T[11], _mm256_mul_pd(wd, _mm256_set1_pd(a[11])));
      }
    }
    double p[3][4];
    for (int l = 0; l < 4; ++l)
      for (int r = 0; r < 3; ++r)
        p[r][l] = static_cast<double>(shaped[3 * (v0 + l) + r]) + static_cast<double>(offsets[3 * (v0 + l) + r]);
    const __m256d x = _mm256_loadu_pd(p[0]), y = _mm256_loadu_pd(p[1]), z = _mm256_loadu_pd(p[2]);
    alignas(16) float out[3][4];
    for (int r = 0; r < 3; ++r) {
      __m256d acc = _mm256_mul_pd(T[4 * r], x);
      acc = _mm256_add_pd(acc, _mm256_mul_pd(T[4 * r + 1], y));
      acc = _mm256_add_pd(acc, _mm256_mul_pd(T[4 * r + 2], z));
      acc = _mm256_add_pd(acc, T[4 * r + 3]);
      acc = _mm256_add_pd(acc, _mm256_set1_pd(tr[r]));
      _mm_store_ps(out[r], _mm256_cvtpd_ps(acc));
    }
    for (int l = 0; l < 4; ++l)
      for (int r = 0; r < 3; ++r) dst[3 * (v0 + l) + r] = out[r][l];
  }
  skin_tiles(weights, A, shaped, offsets, tr, body, V, dst);  // the last V % 4 vertices, the same per vertex
}

// ---- AVX-512F --------------------------------------------------------------------------------


/// NF frames × 48 elements in registers through the `na` listed directions: `pc` holds their
/// coefficients direction-major (pc[NF·a + f]), `rows` their first elements. No branch in the
/// loop: a listed direction is added to every frame of the group, a zero coefficient included
/// (dst + 0·d is dst for every finite d and dst ≠ −0; see blend_avx512). Masked: only the lanes
/// of `mk`.
template <int NF, bool Masked, bool Prefetch = false>
__attribute__((target("avx512f"), always_inline)) inline void blend_strip_avx512(float* const* dst, const float* const* start,
                                                                                 const float* pc, const float* const* rows,
                                                                                 int64_t na, int64_t x0, const __mmask16* mk,
                                                                                 int64_t ahead = 0) {
  __m512 acc[NF][3];
  __mmask16 m[3];
#pragma GCC unroll 3
  for (int q = 0; q < 3; ++q) m[q] = Masked ? mk[q] : static_cast<__mmask16>(0xFFFF);
#pragma GCC unroll 8
  for (int f = 0; f < NF; ++f) {
    const float* s0 = start[f];
#pragma GCC unroll 3
    for (int q = 0; q < 3; ++q)
      acc[f][q] = s0 == nullptr ? _mm512_setzero_ps()
                  : Masked      ? _mm512_maskz_loadu_ps(m[q], s0 + x0 + 16 * q)
                                : _mm512_loadu_ps(s0 + x0 + 16 * q);
  }
  for (int64_t a = 0; a < na; ++a) {
    const float* d = rows[a] + x0;
    if (Prefetch) {  // the same strip of the next columns (the caller's next tile) into L2
      const char* pf = reinterpret_cast<const char*>(d + ahead);
      _mm_prefetch(pf, _MM_HINT_T1);
      _mm_prefetch(pf + 64, _MM_HINT_T1);
      _mm_prefetch(pf + 128, _MM_HINT_T1);
    }
    __m512 dv[3];
#pragma GCC unroll 3
    for (int q = 0; q < 3; ++q) dv[q] = Masked ? _mm512_maskz_loadu_ps(m[q], d + 16 * q) : _mm512_loadu_ps(d + 16 * q);
#pragma GCC unroll 8
    for (int f = 0; f < NF; ++f) {
      const __m512 cv = _mm512_set1_ps(pc[a * NF + f]);
#pragma GCC unroll 3
      for (int q = 0; q < 3; ++q) acc[f][q] = _mm512_add_ps(acc[f][q], _mm512_mul_ps(dv[q], cv));
    }
  }
#pragma GCC unroll 8
  for (int f = 0; f < NF; ++f)
#pragma GCC unroll 3
    for (int q = 0; q < 3; ++q) {
      if (Masked) _mm512_mask_storeu_ps(dst[f] + x0 + 16 * q, m[q], acc[f][q]);
      else _mm512_storeu_ps(dst[f] + x0 + 16 * q, acc[f][q]);
    }
}

/// A group of NF frames over the whole width: the directions that any of them uses listed once
/// (a direction whose NF coefficients are all zero skipped, e.g. 27 of the 36 pose directions of
/// a jaw-only pose), then strip by strip of 48 elements.
template <int NF>
__attribute__((target("avx512f"), always_inline)) inline void blend_group_avx512(float* const* dst, const float* const* start,
                                                                                 const float* const* coef, const float* dirs,
                                                                                 int64_t stride, int64_t K, int64_t w, float* pc,
                                                                                 const float** rows, int64_t ahead) {
  const int64_t na = list_directions<NF>(coef, NF, dirs, stride, K, pc, rows);
  if (na == 0) {  // nothing to add: the start values (or zeros) as they are
    for (int f = 0; f < NF; ++f) start_values(dst[f], start[f], w);
    return;
  }
  const int64_t body = w - w % 48;
  if (ahead > 0)
    for (int64_t x0 = 0; x0 < body; x0 += 48) blend_strip_avx512<NF, false, true>(dst, start, pc, rows, na, x0, nullptr, ahead);
  else
    for (int64_t x0 = 0; x0 < body; x0 += 48) blend_strip_avx512<NF, false>(dst, start, pc, rows, na, x0, nullptr);
  if (body < w) {
    __mmask16 mk[3];
    for (int q = 0; q < 3; ++q) {
      const int64_t rem = w - body - 16 * q;
      mk[q] = rem >= 16 ? static_cast<__mmask16>(0xFFFF) : rem <= 0 ? static_cast<__mmask16>(0)
                                                                      : static_cast<__mmask16>((1u << rem) - 1u);
    }
    blend_strip_avx512<NF, true>(dst, start, pc, rows, na, body, mk);
  }
}

/// Groups of 8 frames (24 accumulators), the rest in groups of 4, 2 and 1.
/// A direction listed for a group is added to each of its frames, so a frame whose coefficient
/// is zero while another's is not gets dst + (±0): the same float as skipping it, except for
/// dst = −0 with a +0 product (→ +0). No sum the FLAME layer blends into can be −0: `offsets`
/// start from +0 (a round-to-nearest sum is −0 only when both terms are), and a −0 of `shaped`
/// (a template coordinate −0 with no identity or expression on it) is read only as
/// (double) shaped + (double) offsets, or times a regressor weight added to a +0 sum, where ±0
/// give the same result. Directions must be finite (io::read_flame_model checks).
__attribute__((target("avx512f"))) void blend_avx512(float* const* dst, const float* const* start, const float* const* coef,
                                                     int n, const float* dirs, int64_t stride, int64_t K, int64_t w) {
  thread_local std::vector<float> pc;
  thread_local std::vector<const float*> rows;
  if (pc.size() < static_cast<size_t>(8 * K)) pc.resize(static_cast<size_t>(8 * K)), rows.resize(static_cast<size_t>(K));
  int i0 = 0;
  // The first group also prefetches the next w columns of the directions (the caller's next
  // tile, when there is one within the stride) while the others find this tile in L2.
  const int64_t ahead = w < stride ? w : 0;
  for (; i0 + 8 <= n; i0 += 8)
    blend_group_avx512<8>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data(), i0 == 0 ? ahead : 0);
  if (i0 + 4 <= n) blend_group_avx512<4>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data(), 0), i0 += 4;
  if (i0 + 2 <= n) blend_group_avx512<2>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data(), 0), i0 += 2;
  if (i0 < n) blend_group_avx512<1>(dst + i0, start + i0, coef + i0, dirs, stride, K, w, pc.data(), rows.data(), i0 == 0 ? ahead : 0);
}

/// One coordinate of eight vertices, shaped + offsets in double, from the interleaved floats.
__attribute__((target("avx512f"), always_inline)) inline __m512d coord_avx512(__m512 s0, __m512 s1, __m512 o0, __m512 o1,
                                                                             __m512i idx) {
  const __m256 sv = _mm512_castps512_ps256(_mm512_permutex2var_ps(s0, idx, s1));
  const __m256 ov = _mm512_castps512_ps256(_mm512_permutex2var_ps(o0, idx, o1));
  return _mm512_add_pd(_mm512_cvtps_pd(sv), _mm512_cvtps_pd(ov));
}

/// Eight vertices a step: the 12 sums in registers (lane l = vertex v0 + l), the coordinates
/// de-interleaved from x0 y0 z0 x1 … by permutes (values only move), the results interleaved back.
__attribute__((target("avx512f"))) void skin_avx512(const float* weights, const double* A, const float* shaped,
                                                    const float* offsets, const double* tr, int64_t V, float* dst) {
  const __m512i ix = _mm512_setr_epi32(0, 3, 6, 9, 12, 15, 18, 21, 0, 0, 0, 0, 0, 0, 0, 0);
  const __m512i iy = _mm512_setr_epi32(1, 4, 7, 10, 13, 16, 19, 22, 0, 0, 0, 0, 0, 0, 0, 0);
  const __m512i iz = _mm512_setr_epi32(2, 5, 8, 11, 14, 17, 20, 23, 0, 0, 0, 0, 0, 0, 0, 0);
  // out[3l + r]: from a = [x0..x7 | y0..y7] (indices 0-15) and b = [z0..z7 | …] (16-23)
  const __m512i lo = _mm512_setr_epi32(0, 8, 16, 1, 9, 17, 2, 10, 18, 3, 11, 19, 4, 12, 20, 5);
  const __m512i hi = _mm512_setr_epi32(13, 21, 6, 14, 22, 7, 15, 23, 0, 0, 0, 0, 0, 0, 0, 0);
  int kind[kJoints];
  joint_kinds(A, kind);
  const int64_t body = V - V % 8;
  for (int64_t v0 = 0; v0 < body; v0 += 8) {
    __m512d T[12];
    for (int e = 0; e < 12; ++e) T[e] = _mm512_setzero_pd();
    for (int j = 0; j < kJoints; ++j) {
      const __m256 wf = _mm256_loadu_ps(weights + j * V + v0);
      if (_mm256_movemask_ps(_mm256_cmp_ps(wf, _mm256_setzero_ps(), _CMP_NEQ_UQ)) == 0) continue;
      const __m512d wd = _mm512_cvtps_pd(wf);
      const double* a = A + j * 12;
      if (kind[j] == 2) {
#pragma GCC unroll 12
        for (int e = 0; e < 12; ++e) T[e] = _mm512_add_pd(T[e], _mm512_mul_pd(wd, _mm512_set1_pd(a[e])));
        continue;
      }
      T[0] = _mm512_add_pd(T[0], _mm512_mul_pd(wd, _mm512_set1_pd(a[0])));
      T[5] = _mm512_add_pd(T[5], _mm512_mul_pd(wd, _mm512_set1_pd(a[5])));
      T[10] = _mm512_add_pd(T[10], _mm512_mul_pd(wd, _mm512_set1_pd(a[10])));
      if (kind[j] == 1) {
        T[3] = _mm512_add_pd(T[3], _mm512_mul_pd(wd, _mm512_set1_pd(a[3])));
        T[7] = _mm512_add_pd(T[7], _mm512_mul_pd(wd, _mm512_set1_pd(a[7])));
        T[11] = _mm512_add_pd(T[11], _mm512_mul_pd(wd, _mm512_set1_pd(a[11])));
      }
    }
    const float* s = shaped + 3 * v0;
    const float* o = offsets + 3 * v0;
    const __m512 s0 = _mm512_loadu_ps(s), s1 = _mm512_castps256_ps512(_mm256_loadu_ps(s + 16));
    const __m512 o0 = _mm512_loadu_ps(o), o1 = _mm512_castps256_ps512(_mm256_loadu_ps(o + 16));
    const __m512d x = coord_avx512(s0, s1, o0, o1, ix), y = coord_avx512(s0, s1, o0, o1, iy),
                  z = coord_avx512(s0, s1, o0, o1, iz);
    __m256 out[3];
    for (int r = 0; r < 3; ++r) {
      __m512d acc = _mm512_mul_pd(T[4 * r], x);
      acc = _mm512_add_pd(acc, _mm512_mul_pd(T[4 * r + 1], y));
      acc = _mm512_add_pd(acc, _mm512_mul_pd(T[4 * r + 2], z));
      acc = _mm512_add_pd(acc, T[4 * r + 3]);
      acc = _mm512_add_pd(acc, _mm512_set1_pd(tr[r]));
      out[r] = _mm512_cvtpd_ps(acc);
    }
    const __m512 a = _mm512_castpd_ps(_mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_castps_pd(out[0])), _mm256_castps_pd(out[1]), 1));
    const __m512 b = _mm512_castps256_ps512(out[2]);
    _mm512_storeu_ps(dst + 3 * v0, _mm512_permutex2var_ps(a, lo, b));
    _mm256_storeu_ps(dst + 3 * v0 + 16, _mm512_castps512_ps256(_mm512_permutex2var_ps(a, hi, b)));
  }
  skin_tiles(weights, A, shaped, offsets, tr, body, V, dst);  // the last V % 8 vertices, the same per vertex
}
#endif

}  // namespace

#if defined(LIPBENCH_FLAME_VECTOR) && !defined(__clang__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void axpy(float* __restrict dst, const float* __restrict src, float c, int64_t n) noexcept {
  for (int64_t x = 0; x < n; ++x) dst[x] = dst[x] + c * src[x];
}

int level() noexcept {
#ifdef LIPBENCH_FLAME_VECTOR
  static const int lvl = [] {
    __builtin_cpu_init();
    if (std::getenv("LIPBENCH_NO_AVX512") == nullptr && __builtin_cpu_supports("avx512f")) return 2;
    if (std::getenv("LIPBENCH_NO_AVX2") == nullptr && __builtin_cpu_supports("avx2")) return 1;
    return 0;
  }();
  return lvl;
#else
  return 0;
#endif
}

void blend(float* const* dst, const float* const* start, const float* const* coef, int n, const float* dirs, int64_t stride,
           int64_t K, int64_t w, int lvl) noexcept {
  lvl = std::min(lvl, level());
#ifdef LIPBENCH_FLAME_VECTOR
  if (lvl >= 2) return blend_avx512(dst, start, coef, n, dirs, stride, K, w);
  if (lvl == 1) return blend_avx2(dst, start, coef, n, dirs, stride, K, w);
#endif
  for (int i = 0; i < n; ++i) start_values(dst[i], start[i], w);  // then in place
  (void)lvl;
  blend_plain(dst, coef, n, dirs, stride, K, w);
}

void blend(float* const* dst, const float* const* coef, int n, const float* dirs, int64_t stride, int64_t K, int64_t w,
           int lvl) noexcept {
  blend(dst, dst, coef, n, dirs, stride, K, w, lvl);
}

void skin(const float* weights, const double* A, const float* shaped, const float* offsets, const double* tr, int64_t V,
          float* dst, int lvl) noexcept {
  lvl = std::min(lvl, level());
#ifdef LIPBENCH_FLAME_VECTOR
  if (lvl >= 2) return skin_avx512(weights, A, shaped, offsets, tr, V, dst);
  if (lvl == 1) return skin_avx2(weights, A, shaped, offsets, tr, V, dst);
#endif
  (void)lvl;
  skin_plain(weights, A, shaped, offsets, tr, V, dst);
}

}  // namespace lipbench::preprocess::flame_kernels
