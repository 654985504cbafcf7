#include "baselines/dtw_align.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"

namespace lipbench::baselines {
namespace {

void check(const FeatureMatrix& a, const FeatureMatrix& b) {
  if (a.rows() == 0 || b.rows() == 0) throw InputError("dtw", "both series need at least one frame");
  if (a.cols() != b.cols())
    throw InputError("dtw", "feature sizes differ: " + std::to_string(a.cols()) + " vs " + std::to_string(b.cols()));
  if (!a.allFinite() || !b.allFinite()) throw InputError("dtw", "non-finite feature value");
}

double dist(const FeatureMatrix& a, int64_t i, const FeatureMatrix& b, int64_t j) {
  double s = 0;
  for (int64_t k = 0; k < a.cols(); ++k) {
    const double d = double(a(i, k)) - double(b(j, k));
    s += d * d;
  }
  return std::sqrt(s);
}

}  // namespace

DtwAlignment dtw_align(const FeatureMatrix& a, const FeatureMatrix& b) {
  check(a, b);
  const int64_t n = a.rows(), m = b.rows();
  if (n > kMaxDtwCells / m) throw InputError("dtw", "series too long for a full cost matrix");
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> D(static_cast<size_t>(n * m));
  auto at = [&](int64_t i, int64_t j) -> double { return i < 0 || j < 0 ? inf : D[static_cast<size_t>(i * m + j)]; };
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < m; ++j) {
      const double prev = (i == 0 && j == 0) ? 0.0 : std::min({at(i - 1, j - 1), at(i - 1, j), at(i, j - 1)});
      D[static_cast<size_t>(i * m + j)] = dist(a, i, b, j) + prev;
    }
  DtwAlignment r;
  r.cost = at(n - 1, m - 1);
  int64_t i = n - 1, j = m - 1;
  r.path.emplace_back(i, j);
  while (i > 0 || j > 0) {
    const double dg = at(i - 1, j - 1), up = at(i - 1, j), lf = at(i, j - 1);
    if (dg <= up && dg <= lf) {
      --i;
      --j;
    } else if (up <= lf) {
      --i;
    } else {
      --j;
    }
    r.path.emplace_back(i, j);
  }
  std::reverse(r.path.begin(), r.path.end());
  return r;
}

double dtw_align_cost(const FeatureMatrix& a, const FeatureMatrix& b) {
  check(a, b);
  const int64_t n = a.rows(), m = b.rows();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> prev(static_cast<size_t>(m), inf), cur(static_cast<size_t>(m));
  for (int64_t i = 0; i < n; ++i) {
    for (int64_t j = 0; j < m; ++j) {
      double best;
      if (i == 0 && j == 0) best = 0;
      else {
        best = inf;
        if (i > 0) best = std::min(best, prev[static_cast<size_t>(j)]);
        if (j > 0) best = std::min(best, cur[static_cast<size_t>(j - 1)]);
        if (i > 0 && j > 0) best = std::min(best, prev[static_cast<size_t>(j - 1)]);
      }
      cur[static_cast<size_t>(j)] = dist(a, i, b, j) + best;
    }
    std::swap(prev, cur);
  }
  return prev[static_cast<size_t>(m - 1)];
}

}  // namespace lipbench::baselines
