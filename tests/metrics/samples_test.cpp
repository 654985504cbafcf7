// The metrics over several predictions of a sequence (metrics/samples.hpp) on tiny arrays with the
// arithmetic written here; ProbTalk3D's shuffle against numpy's own output. The ports of the peers'
// scripts check them on a dataset in tests/cli/samples_test.cpp and tests/cli/protocol_test.cpp.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "core/error.hpp"
#include "metrics/samples.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench::metrics;

TEST_CASE("ProbTalk3dShuffle is numpy's legacy shuffle after np.random.seed(1234)", "[metrics][samples]") {
  // /usr/bin/python3: np.random.seed(1234); x = list(range(10)); np.random.shuffle(x); print(x)
  //   → [7, 2, 9, 1, 0, 8, 4, 5, 6, 3]   (numpy 1.24.2)
  ProbTalk3dShuffle no_draws(1234, 0);
  CHECK(no_draws.next_order(10) == std::vector<size_t>{7, 2, 9, 1, 0, 8, 4, 5, 6, 3});
  // With one draw per sample (np.random.uniform(0, 1): two 32-bit words): np.random.seed(1234);
  // np.random.uniform(0, 1); np.random.shuffle([0]) (draws nothing); np.random.uniform(0, 1) four
  // times; x = list(range(4)); np.random.shuffle(x) → [2, 0, 1, 3]
  ProbTalk3dShuffle one_draw(1234, 1);
  CHECK(one_draw.next_order(1) == std::vector<size_t>{0});
  CHECK(one_draw.next_order(4) == std::vector<size_t>{2, 0, 1, 3});
}

TEST_CASE("diversity_halves_m: mean over (first half, second half) pairs of the mean point distance",
          "[metrics][samples]") {
  // T = 1, V = 2: sample k is every point at (k, 0, 0) · 1 mm. Order {0, 1, 2, 3}: pairs (0, 2),
  // (1, 3), each 2 mm apart → 2 mm. Order {0, 3, 1, 2}: pairs (0, 1), (3, 2), each 1 mm → 1 mm.
  std::vector<std::vector<float>> s(4, std::vector<float>(6, 0.f));
  for (size_t k = 0; k < 4; ++k) s[k][0] = s[k][3] = 0.001f * static_cast<float>(k);
  std::vector<const float*> p = {s[0].data(), s[1].data(), s[2].data(), s[3].data()};
  CHECK(diversity_halves_m(p, {0, 1, 2, 3}, 1, 2) == Approx(0.002).epsilon(1e-6));
  CHECK(diversity_halves_m(p, {0, 3, 1, 2}, 1, 2) == Approx(0.001).epsilon(1e-6));
  // the all-pairs diversity of the same samples: (1+2+3+1+2+1)/6 mm
  CHECK(diversity_m(p, 1, 2) == Approx(10.0 / 6 * 0.001).epsilon(1e-6));
  CHECK_THROWS_AS(diversity_halves_m({p[0], p[1], p[2]}, {0, 1, 2}, 1, 2), lipbench::InputError);  // odd
  CHECK_THROWS_AS(diversity_halves_m(p, {0, 1, 1, 2}, 1, 2), lipbench::InputError);  // not a permutation
  CHECK_THROWS_AS(diversity_halves_m(p, {0, 1, 2}, 1, 2), lipbench::InputError);
}

}  // namespace LIPBENCH_UNITY_ID
