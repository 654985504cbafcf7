#include "metrics/mtm.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <string>

#include "core/error.hpp"

namespace lipbench::metrics {

namespace {

void check_curve(const std::vector<double>& x, const char* what) {
  if (x.empty()) throw InputError(InputName(std::string(what) + " lip distance curve"), "MTM needs a non-empty curve");
  for (double v : x)
    if (!std::isfinite(v)) throw InputError(InputName(std::string(what) + " lip distance curve"), "MTM needs finite values");
}

/// scipy's 'reflect' extension: index i of the infinite half-sample-symmetric continuation.
size_t reflect_index(int64_t i, int64_t n) {
  const int64_t period = 2 * n;
  int64_t m = i % period;
  if (m < 0) m += period;
  return static_cast<size_t>(m < n ? m : period - 1 - m);
}

}  // namespace

std::vector<double> gaussian_smooth(const std::vector<double>& x, double sigma) {
  if (x.empty()) return {};
  if (!(sigma > 0)) throw InputError(InputName("sigma"), "gaussian smoothing needs sigma > 0");
  const auto r = static_cast<int64_t>(4.0 * sigma + 0.5);
  std::vector<double> w(static_cast<size_t>(2 * r + 1));
  double sum = 0;
  for (int64_t k = -r; k <= r; ++k) {
    const double v = std::exp(-0.5 / (sigma * sigma) * static_cast<double>(k * k));
    w[static_cast<size_t>(k + r)] = v;
    sum += v;
  }
  for (double& v : w) v /= sum;
  const auto n = static_cast<int64_t>(x.size());
  std::vector<double> out(x.size());
  for (int64_t i = 0; i < n; ++i) {
    double acc = x[static_cast<size_t>(i)] * w[static_cast<size_t>(r)];
    for (int64_t k = 1; k <= r; ++k)
      acc += (x[reflect_index(i + k, n)] + x[reflect_index(i - k, n)]) * w[static_cast<size_t>(r + k)];
    out[static_cast<size_t>(i)] = acc;
  }
  return out;
}

std::vector<int64_t> local_maxima(const std::vector<double>& x) {
  std::vector<int64_t> peaks;
  const auto n = static_cast<int64_t>(x.size());
  const int64_t i_max = n - 1;
  auto at = [&](int64_t i) { return x[static_cast<size_t>(i)]; };
  for (int64_t i = 1; i < i_max; ++i) {
    if (at(i - 1) < at(i)) {
      int64_t ahead = i + 1;
      while (ahead < i_max && at(ahead) == at(i)) ++ahead;
      if (at(ahead) < at(i)) {
        peaks.push_back((i + ahead - 1) / 2);
        i = ahead;
      }
    }
  }
  return peaks;
}

std::vector<std::pair<int64_t, int64_t>> ddtw_path(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = x.size(), m = y.size();
  std::vector<double> dx(n), dy(m);
  for (size_t i = 0; i < n; ++i) dx[i] = i == 0 ? 0.0 : x[i] - x[i - 1];
  for (size_t j = 0; j < m; ++j) dy[j] = j == 0 ? 0.0 : y[j] - y[j - 1];
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const size_t w = m + 1;
  std::vector<double> D((n + 1) * w, kInf);
  D[0] = 0;
  for (size_t i = 1; i <= n; ++i)
    for (size_t j = 1; j <= m; ++j)
      D[i * w + j] = std::abs(dx[i - 1] - dy[j - 1]) +
                     std::min({D[(i - 1) * w + j], D[i * w + j - 1], D[(i - 1) * w + j - 1]});
  std::vector<std::pair<int64_t, int64_t>> path;
  size_t i = n, j = m;
  while (i > 0 && j > 0) {
    path.emplace_back(static_cast<int64_t>(i - 1), static_cast<int64_t>(j - 1));
    const double diag = D[(i - 1) * w + j - 1], up = D[(i - 1) * w + j], left = D[i * w + j - 1];
    if (diag <= up && diag <= left) {
      --i;
      --j;
    } else if (up <= left) {
      --i;
    } else {
      --j;
    }
  }
  std::reverse(path.begin(), path.end());
  return path;
}

std::optional<double> mtm_frames(const std::vector<double>& d_gt, const std::vector<double>& d_pred, double sigma) {
  check_curve(d_gt, "ground-truth");
  check_curve(d_pred, "predicted");
  const std::vector<double> g = gaussian_smooth(d_gt, sigma), p = gaussian_smooth(d_pred, sigma);
  const auto path = ddtw_path(g, p);
  auto extrema = [](const std::vector<double>& c) {
    std::map<int64_t, bool> e;  // index → is a maximum
    for (int64_t i : local_maxima(c)) e[i] = true;
    std::vector<double> neg(c.size());
    for (size_t i = 0; i < c.size(); ++i) neg[i] = -c[i];
    for (int64_t i : local_maxima(neg)) e[i] = false;
    return e;
  };
  const auto eg = extrema(g), ep = extrema(p);
  std::vector<int64_t> sorted_g;
  for (const auto& [i, kind] : eg) sorted_g.push_back(i);
  double sum = 0;
  int64_t count = 0;
  for (const auto& [ig, ip] : path) {
    auto a = eg.find(ig), b = ep.find(ip);
    if (a == eg.end() || b == ep.end() || a->second != b->second) continue;
    const auto pos = static_cast<size_t>(std::lower_bound(sorted_g.begin(), sorted_g.end(), ig) - sorted_g.begin());
    const int64_t left = pos > 0 ? sorted_g[pos - 1] : 0;
    const int64_t right = pos + 1 < sorted_g.size() ? sorted_g[pos + 1] : static_cast<int64_t>(g.size()) - 1;
    if (left <= ip && ip <= right) {
      sum += static_cast<double>(std::abs(ig - ip));
      ++count;
    }
  }
  if (count == 0) return std::nullopt;
  return sum / static_cast<double>(count);
}

}  // namespace lipbench::metrics
