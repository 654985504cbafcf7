#include "metrics/samples.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "core/error.hpp"

namespace lipbench::metrics {

namespace {

/// mean_t mean_v ‖a_tv − b_tv‖ over n = T·V points, in double.
double mean_distance(const float* a, const float* b, size_t n) {
  double s = 0;
  for (size_t k = 0; k < n; ++k) {
    const double dx = static_cast<double>(a[3 * k]) - b[3 * k], dy = static_cast<double>(a[3 * k + 1]) - b[3 * k + 1],
                 dz = static_cast<double>(a[3 * k + 2]) - b[3 * k + 2];
    s += std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  return s / static_cast<double>(n);
}

}  // namespace

double diversity_m(const std::vector<const float*>& samples, int64_t frames, int64_t vertices) {
  if (samples.size() < 2) throw InputError(InputName("samples"), "diversity needs at least 2 predictions of a sequence");
  if (frames <= 0 || vertices <= 0) throw InputError(InputName("samples"), "diversity needs frames and vertices");
  const auto n = static_cast<size_t>(frames * vertices);
  double total = 0;
  size_t pairs = 0;
  for (size_t i = 0; i + 1 < samples.size(); ++i)
    for (size_t j = i + 1; j < samples.size(); ++j) {
      total += mean_distance(samples[i], samples[j], n);
      ++pairs;
    }
  return total / static_cast<double>(pairs);
}

ProbTalk3dShuffle::ProbTalk3dShuffle(uint32_t seed, int64_t draws_per_sample)
    : gen_(seed), draws_per_sample_(draws_per_sample) {}

std::vector<size_t> ProbTalk3dShuffle::next_order(size_t n) {
  // Each np.random.uniform(0, 1) takes two 32-bit words (numpy's 53-bit double).
  gen_.discard(static_cast<unsigned long long>(2 * draws_per_sample_) * n);
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  for (size_t i = n; i-- > 1;) {
    // numpy's random_interval(max = i): the smallest all-ones mask ≥ i, words drawn until ≤ i.
    uint32_t mask = static_cast<uint32_t>(i);
    mask |= mask >> 1;
    mask |= mask >> 2;
    mask |= mask >> 4;
    mask |= mask >> 8;
    mask |= mask >> 16;
    uint32_t j = 0;
    do j = static_cast<uint32_t>(gen_()) & mask;
    while (j > i);
    std::swap(order[i], order[j]);
  }
  return order;
}

double diversity_halves_m(const std::vector<const float*>& samples, const std::vector<size_t>& order, int64_t frames,
                          int64_t vertices) {
  const size_t m = samples.size();
  if (m < 2 || m % 2 != 0)
    throw InputError(InputName("samples"), "ProbTalk3D's diversity needs an even number of predictions (2 halves), got " + std::to_string(m));
  if (frames <= 0 || vertices <= 0) throw InputError(InputName("samples"), "diversity needs frames and vertices");
  std::vector<bool> seen(m, false);
  if (order.size() != m) throw InputError(InputName("sample order"), "does not have one entry per prediction (diversity)");
  for (size_t k : order) {
    if (k >= m || seen[k]) throw InputError(InputName("sample order"), "is not a permutation of the predictions (diversity)");
    seen[k] = true;
  }
  const auto n = static_cast<size_t>(frames * vertices);
  const size_t half = m / 2;
  double total = 0;
  for (size_t i = 0; i < half; ++i) total += mean_distance(samples[order[i]], samples[order[half + i]], n);
  return total / static_cast<double>(half);
}

MeeCe mee_ce(const float* gt, const std::vector<const float*>& samples, int64_t frames, int64_t vertices,
             const std::vector<int32_t>& lips) {
  if (samples.empty()) throw InputError(InputName("samples"), "MEE/CE need at least one prediction of a sequence");
  if (frames <= 0 || vertices <= 0) throw InputError(InputName("samples"), "MEE/CE need frames and vertices");
  if (lips.empty()) throw InputError(InputName("lip region"), "MEE/CE need the lip region, which is empty");
  const auto V = static_cast<size_t>(vertices);
  const double inv_n = 1.0 / static_cast<double>(samples.size());
  MeeCe r;
  r.frames = frames;
  std::vector<double> lve(samples.size() * static_cast<size_t>(frames));
  for (int64_t t = 0; t < frames; ++t) {
    const size_t base = static_cast<size_t>(t) * V * 3;
    double mee = 0;
    for (int32_t v : lips) {
      double d2 = 0;
      for (size_t c = 0; c < 3; ++c) {
        const size_t k = base + static_cast<size_t>(v) * 3 + c;
        double m = 0;
        for (const float* s : samples) m += s[k];
        const double d = static_cast<double>(gt[k]) - m * inv_n;
        d2 += d * d;
      }
      mee = std::max(mee, d2);
    }
    r.mee_sum_m2 += mee;
    for (size_t i = 0; i < samples.size(); ++i) {
      double mx = 0;
      for (int32_t v : lips) {
        double d2 = 0;
        for (size_t c = 0; c < 3; ++c) {
          const size_t k = base + static_cast<size_t>(v) * 3 + c;
          const double d = static_cast<double>(gt[k]) - samples[i][k];
          d2 += d * d;
        }
        mx = std::max(mx, d2);
      }
      lve[i * static_cast<size_t>(frames) + static_cast<size_t>(t)] = mx;
    }
  }
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < samples.size(); ++i) {
    double s = 0;
    for (int64_t t = 0; t < frames; ++t) s += lve[i * static_cast<size_t>(frames) + static_cast<size_t>(t)];
    if (s < best) {
      best = s;
      r.closest = static_cast<int64_t>(i);
    }
  }
  r.ce_sum_m2 = best;
  return r;
}

}  // namespace lipbench::metrics
