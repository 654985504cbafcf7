#pragma once
/// \file stats.hpp
/// Confidence intervals of a mean over sequences, for the report's bracketed CIs.
///
///   std::vector<double> v = {1.42, 1.51, 1.38};                 // one value per sequence (mm)
///   auto [lo, hi] = bootstrap_ci95(v, 1000, 12345);             // the same for the same seed
#include <cstdint>
#include <utility>
#include <vector>

namespace lipbench::reports {

/// Percentile bootstrap 95 % CI of the mean of `values` (resampling sequences with replacement,
/// std::mt19937_64 seeded with `seed`; the 2.5 % and 97.5 % points of the sorted resample means,
/// linearly interpolated), deterministic for a seed. `values`: one per sequence, any unit; the
/// interval is in the same unit. Returns {low, high}; {v, v} for a single value or resamples ≤ 0;
/// {NaN, NaN} for no values.
std::pair<double, double> bootstrap_ci95(const std::vector<double>& values, int resamples, uint64_t seed);

}  // namespace lipbench::reports
