// The peers' dialects outside "all" (lve_3diface, dtw_face_3diface, lip_distance_bias, mtm) and
// their building blocks, on tiny arrays with the arithmetic written here. The numpy ports of the
// peers' scripts check them on a dataset in tests/cli/protocol_test.cpp.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "core/error.hpp"
#include "metrics/dtw.hpp"
#include "metrics/dtw_face.hpp"
#include "metrics/sequence_scorer.hpp"
#include "metrics/mtm.hpp"
#include "metrics/registry.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::LipPair;
using lipbench::VertexArray;
using namespace lipbench::metrics;

TEST_CASE("gaussian_smooth is scipy's gaussian_filter1d (truncate 4, mode reflect)", "[metrics][mtm]") {
  // An impulse far from the ends gives the normalised kernel exp(-k²/(2σ²)) / Σ, radius int(4σ + 0.5).
  std::vector<double> x(41, 0.0);
  x[20] = 1.0;
  const std::vector<double> y = gaussian_smooth(x, 2.0);
  double z = 0;
  for (int k = -8; k <= 8; ++k) z += std::exp(-k * k / 8.0);
  for (int k = -8; k <= 8; ++k) CHECK(y[static_cast<size_t>(20 + k)] == Approx(std::exp(-k * k / 8.0) / z).epsilon(1e-12));
  CHECK(y[11] == 0.0);  // outside the radius
  CHECK(y[29] == 0.0);
  // A constant stays constant, also on a curve shorter than the kernel (reflected several times).
  for (double v : gaussian_smooth(std::vector<double>(3, 2.5), 2.0)) CHECK(v == Approx(2.5).epsilon(1e-14));
  // reflect mirrors about the edge with the edge sample repeated: [a b | b a] for σ = 0.25 (radius 1).
  const double w1 = std::exp(-8.0), w0 = 1.0, s = w0 + 2 * w1;
  const std::vector<double> e = gaussian_smooth({1.0, 3.0}, 0.25);
  CHECK(e[0] == Approx((1.0 * w1 + 1.0 * w0 + 3.0 * w1) / s).epsilon(1e-14));
  CHECK(e[1] == Approx((1.0 * w1 + 3.0 * w0 + 3.0 * w1) / s).epsilon(1e-14));
}

TEST_CASE("local_maxima is scipy's find_peaks without conditions", "[metrics][mtm]") {
  CHECK(local_maxima({0, 2, 1, 3, 0}) == std::vector<int64_t>{1, 3});
  CHECK(local_maxima({3, 1, 2}).empty());                              // end samples are never peaks
  CHECK(local_maxima({0, 1, 1, 1, 0}) == std::vector<int64_t>{2});    // flat top: its middle
  CHECK(local_maxima({0, 1, 1, 0}) == std::vector<int64_t>{1});       // even plateau: rounded down
  CHECK(local_maxima({0, 1, 1, 2, 0}) == std::vector<int64_t>{3});    // a step up is not a peak
  CHECK(local_maxima({0, 1, 1}).empty());                              // a plateau reaching the end
}

TEST_CASE("ddtw_path and mtm_frames", "[metrics][mtm]") {
  // Identical curves: the diagonal path, every extremum matched at distance 0.
  const std::vector<double> a = {0, 1, 3, 1, 0, 2, 4, 2, 0, 1, 0};
  const auto p = ddtw_path(a, a);
  REQUIRE(p.size() == a.size());
  for (size_t i = 0; i < p.size(); ++i) CHECK((p[i].first == static_cast<int64_t>(i) && p[i].second == static_cast<int64_t>(i)));
  REQUIRE(mtm_frames(a, a).has_value());
  CHECK(*mtm_frames(a, a) == 0.0);
  // A flat prediction has no extrema: no pair matches.
  CHECK(!mtm_frames(a, std::vector<double>(a.size(), 1.0)).has_value());
  // x = [0, 5] against y = [0, 0, 0, 5]: derivatives [0, 5] and [0, 0, 0, 5]; the costs are 0 except
  // |0 − 5| = 5, so the path runs along the first row and then takes the diagonal to (1, 3).
  const auto q = ddtw_path({0, 5}, {0, 0, 0, 5});
  const std::vector<std::pair<int64_t, int64_t>> want = {{0, 0}, {0, 1}, {0, 2}, {1, 3}};
  CHECK(q == want);
  CHECK_THROWS_AS(mtm_frames({}, a), lipbench::InputError);
}

TEST_CASE("dtw_face_mm: whole-frame L1 DTW / T_G / V", "[metrics][dtw]") {
  // V = 1, two frames each. G = (0,0,0), (1,0,0); P = (0,0,0), (0,0,0) in meters.
  // Costs (mm, L1): c(0,0)=0, c(0,1)=0, c(1,0)=1000, c(1,1)=1000.
  // D[1,1]=0, D[1,2]=0, D[2,1]=1000, D[2,2]=1000 + min(0, 0, 1000) = 1000 → 1000 / 2 / 1 = 500.
  const std::vector<float> g = {0, 0, 0, 1, 0, 0}, pr = {0, 0, 0, 0, 0, 0};
  CHECK(dtw_face_mm(g.data(), 2, pr.data(), 2, 1) == Approx(500.0));
  // The cost-matrix DTW equals the scalar DTW on curves.
  const std::vector<double> c = {0, 0, 1000, 1000};
  CHECK(dtw_cost_matrix(c.data(), 2, 2) == 1000.0);
  CHECK_THROWS_AS(dtw_face_mm(g.data(), 0, pr.data(), 2, 1), lipbench::InputError);
}

TEST_CASE("lve_3diface and lip_distance_bias from the scorer", "[metrics][3diface]") {
  // V = 3, lips {0, 1}, lip pair (0, 2); two frames. Errors (m): frame 0 vertex 0 (0.001, 0.002, 0.002)
  // → ‖e‖² = 9e-6 m², vertex 1 0; frame 1 vertex 1 (0, 0, 0.003) → 9e-6 m².
  // lve_3diface = mean_t max_v mean_xyz (e·1000)² = (9/3 + 9/3) / 2 = 3 mm².
  std::vector<float> G = {0, 0, 0, 1, 0, 0, 0, 0.01f, 0, /**/ 0, 0, 0, 1, 0, 0, 0, 0.02f, 0};
  std::vector<float> P = G;
  P[0] += 0.001f, P[1] += 0.002f, P[2] += 0.002f;
  P[9 + 5] += 0.003f;
  VertexArray g = VertexArray::from_vector(G, 2, 3), p = VertexArray::from_vector(P, 2, 3);
  const std::vector<int32_t> lips = {0, 1};
  ScoreSettings s;
  s.metrics = {"lve_3diface", "lip_distance_bias"};
  s.lips = &lips;
  s.lip_pair = LipPair{0, 2};
  const SequenceScore sc = score_sequence(p, g, s);
  CHECK(sc.values.at("lve_3diface") == Approx(3.0).epsilon(1e-6));
  // d_G = 10, 20 mm; d_P = ‖(0.001, 0.002, 0.002) − (0, 0.01, 0)‖ = sqrt(1 + 64 + 4) mm, and 20 mm.
  const double dp0 = std::sqrt(1.0 + 64.0 + 4.0);
  CHECK(sc.values.at("lip_distance_bias") == Approx(((10.0 - dp0) + 0.0) / 2.0).epsilon(1e-6));
  // Not part of "all": an eval without --metrics keeps its output.
  for (const std::string& n : parse_metric_list("all"))
    CHECK((n != "lve_3diface" && n != "dtw_face_3diface" && n != "lip_distance_bias" && n != "mtm"));
  CHECK(parse_metric_list("all").size() == 12);
  CHECK(parse_metric_list("mtm,lve_3diface") == std::vector<std::string>{"mtm", "lve_3diface"});
}

}  // namespace LIPBENCH_UNITY_ID
