#include "metrics/frame_kernels.hpp"

#include <cmath>

// Function multi-versioning (GCC ifunc). AVX2 without FMA: the AVX2 clone does exactly the
// baseline's arithmetic, only wider; contraction into FMA is impossible without the fma target.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && !defined(LIPBENCH_NO_CLONES)
#define LIPBENCH_KERNEL __attribute__((target_clones("avx2", "default")))
#else
#define LIPBENCH_KERNEL
#endif

namespace lipbench::metrics {

LIPBENCH_KERNEL
void squared_distances(const float* __restrict p, const float* __restrict g, int64_t vertices,
                       double* __restrict sq) noexcept {
  for (int64_t v = 0; v < vertices; ++v) {
    const double dx = static_cast<double>(p[3 * v]) - static_cast<double>(g[3 * v]);
    const double dy = static_cast<double>(p[3 * v + 1]) - static_cast<double>(g[3 * v + 1]);
    const double dz = static_cast<double>(p[3 * v + 2]) - static_cast<double>(g[3 * v + 2]);
    sq[v] = dx * dx + dy * dy + dz * dz;
  }
}

LIPBENCH_KERNEL
double sum_sqrt(const double* __restrict x, int64_t n) noexcept {
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  int64_t i = 0;
  for (; i + 4 <= n; i += 4) {
    s0 += std::sqrt(x[i]);
    s1 += std::sqrt(x[i + 1]);
    s2 += std::sqrt(x[i + 2]);
    s3 += std::sqrt(x[i + 3]);
  }
  double s = (s0 + s1) + (s2 + s3);
  for (; i < n; ++i) s += std::sqrt(x[i]);
  return s;
}

LIPBENCH_KERNEL
void velocity_squared(const float* __restrict p, const float* __restrict g, int64_t vertices,
                      double* __restrict prev, double* __restrict vsq) noexcept {
  for (int64_t v = 0; v < vertices; ++v) {
    const double dx = static_cast<double>(p[3 * v]) - static_cast<double>(g[3 * v]);
    const double dy = static_cast<double>(p[3 * v + 1]) - static_cast<double>(g[3 * v + 1]);
    const double dz = static_cast<double>(p[3 * v + 2]) - static_cast<double>(g[3 * v + 2]);
    const double vx = dx - prev[3 * v], vy = dy - prev[3 * v + 1], vz = dz - prev[3 * v + 2];
    prev[3 * v] = dx;
    prev[3 * v + 1] = dy;
    prev[3 * v + 2] = dz;
    vsq[v] = vx * vx + vy * vy + vz * vz;
  }
}

LIPBENCH_KERNEL
void squared_distances_velocity(const float* __restrict p, const float* __restrict g, int64_t vertices,
                                double* __restrict sq, double* __restrict prev, double* __restrict vsq) noexcept {
  for (int64_t v = 0; v < vertices; ++v) {
    const double dx = static_cast<double>(p[3 * v]) - static_cast<double>(g[3 * v]);
    const double dy = static_cast<double>(p[3 * v + 1]) - static_cast<double>(g[3 * v + 1]);
    const double dz = static_cast<double>(p[3 * v + 2]) - static_cast<double>(g[3 * v + 2]);
    const double vx = dx - prev[3 * v], vy = dy - prev[3 * v + 1], vz = dz - prev[3 * v + 2];
    prev[3 * v] = dx;
    prev[3 * v + 1] = dy;
    prev[3 * v + 2] = dz;
    sq[v] = dx * dx + dy * dy + dz * dz;
    vsq[v] = vx * vx + vy * vy + vz * vz;
  }
}

LIPBENCH_KERNEL
void template_squared_distances(const float* __restrict x, const double* __restrict tmpl,
                                const int32_t* __restrict idx, size_t n, double* __restrict out) noexcept {
  for (size_t k = 0; k < n; ++k) {
    const int64_t b = 3 * static_cast<int64_t>(idx[k]);
    const double dx = static_cast<double>(x[b]) - tmpl[b];
    const double dy = static_cast<double>(x[b + 1]) - tmpl[b + 1];
    const double dz = static_cast<double>(x[b + 2]) - tmpl[b + 2];
    out[k] = dx * dx + dy * dy + dz * dz;
  }
}

}  // namespace lipbench::metrics
