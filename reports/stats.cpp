#include "reports/stats.hpp"

#include <algorithm>
#include <cmath>
#include <random>

namespace lipbench::reports {

std::pair<double, double> bootstrap_ci95(const std::vector<double>& values, int resamples, uint64_t seed) {
  if (values.empty()) return {std::nan(""), std::nan("")};
  if (values.size() == 1 || resamples <= 0) return {values[0], values[0]};
  std::mt19937_64 rng(seed);
  const size_t n = values.size();
  std::vector<double> means(static_cast<size_t>(resamples));
  for (auto& m : means) {
    double s = 0;
    for (size_t i = 0; i < n; ++i) s += values[static_cast<size_t>(rng() % n)];
    m = s / static_cast<double>(n);
  }
  std::sort(means.begin(), means.end());
  auto q = [&](double p) {
    double pos = p * static_cast<double>(means.size() - 1);
    size_t lo = static_cast<size_t>(std::floor(pos));
    size_t hi = std::min(lo + 1, means.size() - 1);
    double f = pos - static_cast<double>(lo);
    return means[lo] * (1 - f) + means[hi] * f;
  };
  return {q(0.025), q(0.975)};
}

}  // namespace lipbench::reports
