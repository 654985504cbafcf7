#include "metrics/dtw.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "core/error.hpp"

namespace lipbench::metrics {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

void check_inputs(const double* a, size_t n, const double* b, size_t m) {
  if (n == 0 || m == 0)
    throw InputError(InputName("DTW curves"), "DTW needs two non-empty curves, got lengths " + std::to_string(n) + " and " +
                             std::to_string(m));
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) throw InputError(InputName("DTW curves"), "value " + std::to_string(i) + " of the first curve is not finite");
  for (size_t j = 0; j < m; ++j)
    if (!std::isfinite(b[j])) throw InputError(InputName("DTW curves"), "value " + std::to_string(j) + " of the second curve is not finite");
}

}  // namespace

double dtw_cost(const double* a, size_t n, const double* b, size_t m) {
  check_inputs(a, n, b, m);
  // Two rows of D; prev = row i−1, cur = row i. Column 0 is the ∞ border (row 0: D[0,0] = 0).
  std::vector<double> prev(m + 1, kInf), cur(m + 1, kInf);
  prev[0] = 0.0;
  for (size_t i = 1; i <= n; ++i) {
    cur[0] = kInf;
    const double ai = a[i - 1];
    for (size_t j = 1; j <= m; ++j)
      cur[j] = std::abs(ai - b[j - 1]) + std::min({prev[j - 1], prev[j], cur[j - 1]});
    std::swap(prev, cur);
  }
  return prev[m];
}

double dtw_cost_matrix(const double* cost, size_t n, size_t m) {
  if (n == 0 || m == 0)
    throw InputError(InputName("DTW cost matrix"), "DTW needs two non-empty sequences, got lengths " + std::to_string(n) + " and " +
                             std::to_string(m));
  std::vector<double> prev(m + 1, kInf), cur(m + 1, kInf);
  prev[0] = 0.0;
  for (size_t i = 1; i <= n; ++i) {
    cur[0] = kInf;
    const double* row = cost + (i - 1) * m;
    for (size_t j = 1; j <= m; ++j) cur[j] = row[j - 1] + std::min({prev[j - 1], prev[j], cur[j - 1]});
    std::swap(prev, cur);
  }
  return prev[m];
}

DtwResult dtw_path(const double* a, size_t n, const double* b, size_t m) {
  check_inputs(a, n, b, m);
  constexpr size_t kMaxCells = size_t{1} << 26;
  if (n + 1 > kMaxCells / (m + 1))
    throw InputError(InputName("DTW curves"), "a DTW path for curves of " + std::to_string(n) + " and " + std::to_string(m) +
                             " values needs too much memory; use dtw_cost");
  const size_t w = m + 1;
  std::vector<double> D((n + 1) * w, kInf);
  D[0] = 0.0;
  for (size_t i = 1; i <= n; ++i)
    for (size_t j = 1; j <= m; ++j)
      D[i * w + j] = std::abs(a[i - 1] - b[j - 1]) +
                     std::min({D[(i - 1) * w + j - 1], D[(i - 1) * w + j], D[i * w + j - 1]});
  DtwResult r;
  r.cost = D[n * w + m];
  // (i, j) index the curves (0-based); D[i][j] is then the diagonal predecessor of cell (i, j).
  size_t i = n - 1, j = m - 1;
  r.path.emplace_back(static_cast<int64_t>(i), static_cast<int64_t>(j));
  while (i > 0 || j > 0) {
    const double diag = D[i * w + j], up = D[i * w + j + 1], left = D[(i + 1) * w + j];
    if (diag <= up && diag <= left) {
      --i;
      --j;
    } else if (up <= left) {
      --i;
    } else {
      --j;
    }
    r.path.emplace_back(static_cast<int64_t>(i), static_cast<int64_t>(j));
  }
  std::reverse(r.path.begin(), r.path.end());
  return r;
}

}  // namespace lipbench::metrics
