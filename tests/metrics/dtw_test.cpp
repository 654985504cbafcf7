// DTW against hand-worked matrices and a brute-force enumeration of all monotone paths.
#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <random>

#include "core/error.hpp"
#include "metrics/dtw.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::InputError;
using lipbench::metrics::dtw_cost;
using lipbench::metrics::dtw_path;
using Path = std::vector<std::pair<int64_t, int64_t>>;

namespace {

// Minimum over every path (0,0) -> (n-1,m-1) with steps (1,1), (1,0), (0,1) of Σ |a_i − b_j|,
// by exhaustive recursion (no dynamic programming).
double brute_force(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = a.size(), m = b.size();
  double best = std::numeric_limits<double>::infinity();
  std::function<void(size_t, size_t, double)> walk = [&](size_t i, size_t j, double acc) {
    acc += std::abs(a[i] - b[j]);
    if (i == n - 1 && j == m - 1) {
      best = std::min(best, acc);
      return;
    }
    if (i + 1 < n && j + 1 < m) walk(i + 1, j + 1, acc);
    if (i + 1 < n) walk(i + 1, j, acc);
    if (j + 1 < m) walk(i, j + 1, acc);
  };
  walk(0, 0, 0.0);
  return best;
}

double cost(const std::vector<double>& a, const std::vector<double>& b) { return dtw_cost(a.data(), a.size(), b.data(), b.size()); }

}  // namespace

TEST_CASE("DTW hand case with a diagonal/up tie", "[metrics][dtw]") {
  // a = [0, 1, 2] (rows), b = [0, 2] (columns). |a_i − b_j| = [[0,2],[1,1],[2,0]].
  // D[1][1] = 0 + D[0][0] = 0;  D[1][2] = 2 + min(∞, ∞, 0) = 2
  // D[2][1] = 1 + min(∞, 0, ∞) = 1;  D[2][2] = 1 + min(D11=0, D12=2, D21=1) = 1
  // D[3][1] = 2 + min(∞, 1, ∞) = 3;  D[3][2] = 0 + min(D21=1, D22=1, D31=3) = 1  -> cost 1
  // Traceback from (2,1): diag D[2][1]=1, up D[2][2]=1, left D[3][1]=3 -> tie, diagonal first
  // -> (1,0); then diag ∞, up D[1][1]=0, left ∞ -> (0,0).
  std::vector<double> a{0, 1, 2}, b{0, 2};
  CHECK(cost(a, b) == 1.0);
  auto r = dtw_path(a.data(), a.size(), b.data(), b.size());
  CHECK(r.cost == 1.0);
  CHECK(r.path == Path{{0, 0}, {1, 0}, {2, 1}});
}

TEST_CASE("DTW of a single value against a curve", "[metrics][dtw]") {
  // a = [1]: the only path visits every column: |1−0| + |1−2| + |1−3| = 4.
  std::vector<double> a{1}, b{0, 2, 3};
  CHECK(cost(a, b) == 4.0);
  CHECK(cost(b, a) == 4.0);
  CHECK(dtw_path(a.data(), 1, b.data(), 3).path == Path{{0, 0}, {0, 1}, {0, 2}});
  CHECK(dtw_path(b.data(), 3, a.data(), 1).path == Path{{0, 0}, {1, 0}, {2, 0}});
  std::vector<double> one{2.5}, other{0.5};
  CHECK(cost(one, other) == 2.0);
}

TEST_CASE("DTW of all-equal curves takes the diagonal on ties", "[metrics][dtw]") {
  std::vector<double> a{3, 3, 3}, b{3, 3, 3};
  auto r = dtw_path(a.data(), 3, b.data(), 3);
  CHECK(r.cost == 0.0);
  CHECK(r.path == Path{{0, 0}, {1, 1}, {2, 2}});
}

TEST_CASE("DTW hand case: lip curves [0,0] vs [5,10]", "[metrics][dtw]") {
  // Rows [5, 10] each. D11 = 5, D12 = 15, D21 = 10, D22 = 10 + min(5, 15, 10) = 15.
  std::vector<double> g{0, 0}, p{5, 10};
  CHECK(cost(g, p) == 15.0);
  // Traceback from (1,1): diag D11 = 5, up D12 = 15, left D21 = 10 -> diagonal.
  CHECK(dtw_path(g.data(), 2, p.data(), 2).path == Path{{0, 0}, {1, 1}});
}

TEST_CASE("DTW equals brute force on random short series", "[metrics][dtw]") {
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> len(1, 7);
  std::uniform_real_distribution<double> val(0.0, 10.0);
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<double> a(static_cast<size_t>(len(rng))), b(static_cast<size_t>(len(rng)));
    for (double& x : a) x = trial % 3 == 0 ? std::round(val(rng)) : val(rng);  // rounded -> many ties
    for (double& x : b) x = trial % 3 == 0 ? std::round(val(rng)) : val(rng);
    const double expected = brute_force(a, b);
    const double c = cost(a, b);
    INFO("trial " << trial << " n=" << a.size() << " m=" << b.size());
    CHECK(c == Approx(expected).epsilon(1e-12).margin(1e-12));
    CHECK(cost(b, a) == Approx(c).epsilon(1e-12).margin(1e-12));
    auto r = dtw_path(a.data(), a.size(), b.data(), b.size());
    CHECK(r.cost == c);
    // The path is a valid warping path whose cost is the optimum.
    REQUIRE(!r.path.empty());
    CHECK(r.path.front() == std::pair<int64_t, int64_t>{0, 0});
    CHECK(r.path.back() == std::pair<int64_t, int64_t>{static_cast<int64_t>(a.size()) - 1,
                                                        static_cast<int64_t>(b.size()) - 1});
    double along = 0;
    for (size_t k = 0; k < r.path.size(); ++k) {
      auto [i, j] = r.path[k];
      along += std::abs(a[static_cast<size_t>(i)] - b[static_cast<size_t>(j)]);
      if (k > 0) {
        const int64_t di = i - r.path[k - 1].first, dj = j - r.path[k - 1].second;
        CHECK(((di == 1 && dj == 1) || (di == 1 && dj == 0) || (di == 0 && dj == 1)));
      }
    }
    CHECK(along == Approx(c).epsilon(1e-12).margin(1e-12));
  }
}

TEST_CASE("DTW rejects empty and non-finite input", "[metrics][dtw]") {
  std::vector<double> a{1, 2}, nan{1, std::numeric_limits<double>::quiet_NaN()};
  CHECK_THROWS_AS(dtw_cost(a.data(), 0, a.data(), 2), InputError);
  CHECK_THROWS_AS(dtw_cost(a.data(), 2, a.data(), 0), InputError);
  CHECK_THROWS_AS(dtw_path(a.data(), 0, a.data(), 2), InputError);
  CHECK_THROWS_WITH(dtw_cost(a.data(), 2, nan.data(), 2), Catch::Contains("not finite"));
  CHECK_THROWS_AS(dtw_path(nan.data(), 2, a.data(), 2), InputError);
}

TEST_CASE("DTW path refuses a matrix that is too large before allocating", "[metrics][dtw]") {
  std::vector<double> big(10000, 1.0);
  CHECK_THROWS_WITH(dtw_path(big.data(), big.size(), big.data(), big.size()), Catch::Contains("too much memory"));
  CHECK(dtw_cost(big.data(), big.size(), big.data(), 1) == 0.0);  // the O(m) version has no limit
}

}  // namespace LIPBENCH_UNITY_ID
