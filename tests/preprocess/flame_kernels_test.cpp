// The FLAME layer's inner loops (preprocess/flame_kernels.hpp): every vector level computes the
// bits of the loops as the header writes them, here written out again one element at a time (the
// blend: a float32 multiply, then an add, coefficient by coefficient; the skinning: every joint
// summed, zero weights included).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "preprocess/flame_kernels.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench::preprocess;

namespace {

std::vector<float> uniform(std::mt19937& g, size_t n, float lo, float hi) {
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = u(g);
  return v;
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

/// The blend as the header writes it, element by element: from `start` (n × w), each non-zero
/// coefficient's product added in order.
std::vector<float> blend_reference(std::vector<float> start, const std::vector<float>& coef, const std::vector<float>& dirs,
                                   int n, int64_t K, int64_t stride, int64_t w) {
  for (int i = 0; i < n; ++i)
    for (int64_t x = 0; x < w; ++x) {
      float acc = start[static_cast<size_t>(i * w + x)];
      for (int64_t k = 0; k < K; ++k) {
        const float c = coef[static_cast<size_t>(i * K + k)];
        if (c == 0.0f) continue;
        const float prod = c * dirs[static_cast<size_t>(k * stride + x)];
        acc = acc + prod;
      }
      start[static_cast<size_t>(i * w + x)] = acc;
    }
  return start;
}

/// The skinning as the header writes it, vertex by vertex: every joint and every entry summed
/// (zeros included), then the transform left to right; and every level the CPU has against it.
void check_skin_levels(const std::vector<float>& weights, const std::vector<double>& A, const std::vector<float>& shaped,
                       const std::vector<float>& offsets, const double* tr, int64_t V) {
  constexpr int J = flame_kernels::kJoints;
  std::vector<float> want(static_cast<size_t>(3 * V));
  for (int64_t v = 0; v < V; ++v) {
    double T[12] = {};
    for (int j = 0; j < J; ++j)
      for (int e = 0; e < 12; ++e) {
        const double prod = static_cast<double>(weights[static_cast<size_t>(j * V + v)]) * A[static_cast<size_t>(j * 12 + e)];
        T[e] = T[e] + prod;
      }
    double p[3];
    for (int r = 0; r < 3; ++r)
      p[r] = static_cast<double>(shaped[static_cast<size_t>(3 * v + r)]) + static_cast<double>(offsets[static_cast<size_t>(3 * v + r)]);
    for (int r = 0; r < 3; ++r) {
      double acc = T[4 * r] * p[0];
      const double py = T[4 * r + 1] * p[1], pz = T[4 * r + 2] * p[2];
      acc = acc + py;
      acc = acc + pz;
      acc = acc + T[4 * r + 3];
      acc = acc + tr[r];
      want[static_cast<size_t>(3 * v + r)] = static_cast<float>(acc);
    }
  }
  for (int lvl = 0; lvl <= flame_kernels::level(); ++lvl) {
    std::vector<float> got(static_cast<size_t>(3 * V), std::nanf(""));
    flame_kernels::skin(weights.data(), A.data(), shaped.data(), offsets.data(), tr, V, got.data(), lvl);
    INFO("level " << lvl << ", V " << V);
    CHECK(same_bits(got, want));
  }
}

}  // namespace

TEST_CASE("flame kernels: the blend at every vector level equals the element-by-element loop bit for bit", "[flame][kernels]") {
  std::mt19937 g(11);
  const int top = flame_kernels::level();
  INFO("CPU level " << top << " (2 AVX-512F, 1 AVX2, 0 plain)");
  for (const int64_t w : {int64_t{1}, int64_t{15}, int64_t{16}, int64_t{17}, int64_t{63}, int64_t{64}, int64_t{65}, int64_t{221}, int64_t{512}}) {
    for (const int n : {1, 3, 4, 5, 16}) {
      const int64_t K = 37, stride = w + 29;
      const auto dirs = uniform(g, static_cast<size_t>(K * stride), -1e-2f, 1e-2f);
      auto coef = uniform(g, static_cast<size_t>(n * K), -3.0f, 3.0f);
      // zeros: some per frame, one direction zero for every frame, -0.0 too
      for (size_t i = 0; i < coef.size(); i += 5) coef[i] = (i % 2) ? 0.0f : -0.0f;
      for (int i = 0; i < n; ++i) coef[static_cast<size_t>(i * K + 7)] = 0.0f;
      const auto start = uniform(g, static_cast<size_t>(n * w), -0.2f, 0.2f);
      const std::vector<float> want = blend_reference(start, coef, dirs, n, K, stride, w);
      for (int lvl = 0; lvl <= top; ++lvl) {
        std::vector<float> got = start;
        std::vector<float*> dst;
        std::vector<const float*> cf;
        for (int i = 0; i < n; ++i) {
          dst.push_back(got.data() + i * w);
          cf.push_back(coef.data() + i * K);
        }
        flame_kernels::blend(dst.data(), cf.data(), n, dirs.data(), stride, K, w, lvl);
        INFO("level " << lvl << ", w " << w << ", frames " << n);
        CHECK(same_bits(got, want));
      }
      // and axpy, one direction over the whole row
      std::vector<float> a = start, b = start;
      flame_kernels::axpy(a.data(), dirs.data(), 0.37f, w);
      for (int64_t x = 0; x < w; ++x) {
        const float prod = 0.37f * dirs[static_cast<size_t>(x)];
        b[static_cast<size_t>(x)] = b[static_cast<size_t>(x)] + prod;
      }
      CHECK(same_bits(a, b));
    }
  }
}

TEST_CASE("flame kernels: the skinning at every vector level equals the per-vertex sums over every joint", "[flame][kernels]") {
  std::mt19937 g(5);
  constexpr int J = flame_kernels::kJoints;
  for (const int64_t V : {int64_t{1}, int64_t{7}, int64_t{8}, int64_t{9}, int64_t{130}, int64_t{1003}}) {
    auto weights = uniform(g, static_cast<size_t>(J * V), 0.0f, 1.0f);  // joint-major
    // zero weights: scattered, a whole joint over the first 16 vertices, joint 4 everywhere
    for (size_t i = 0; i < weights.size(); i += 3) weights[i] = 0.0f;
    for (int64_t v = 0; v < std::min<int64_t>(16, V); ++v) weights[static_cast<size_t>(1 * V + v)] = 0.0f;
    for (int64_t v = 0; v < V; ++v) weights[static_cast<size_t>(4 * V + v)] = 0.0f;
    std::vector<double> A(J * 12);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (auto& a : A) a = u(g);
    const auto shaped = uniform(g, static_cast<size_t>(3 * V), -0.1f, 0.1f);
    const auto offsets = uniform(g, static_cast<size_t>(3 * V), -1e-3f, 1e-3f);
    const double tr[3] = {0.01, -0.02, 0.5};
    check_skin_levels(weights, A, shaped, offsets, tr, V);
  }
}

TEST_CASE("flame kernels: the blend from a start of its own or from +0, in groups of 8 frames and the rest, equals the element loop",
          "[flame][kernels]") {
  // dst[i] = start[i] + Σ_k coef·dir (start null: +0), a zero coefficient skipped: the loop as the
  // header writes it. Starts hold +0 values too (the header's one exception is a −0 start).
  std::mt19937 g(23);
  const int top = flame_kernels::level();
  for (const int64_t w : {int64_t{1}, int64_t{47}, int64_t{48}, int64_t{49}, int64_t{95}, int64_t{576}, int64_t{601}}) {
    for (const int n : {1, 2, 7, 8, 9, 17, 24}) {
      const int64_t K = 23, stride = w + 13;
      const auto dirs = uniform(g, static_cast<size_t>(K * stride), -1e-2f, 1e-2f);
      auto coef = uniform(g, static_cast<size_t>(n * K), -3.0f, 3.0f);
      for (size_t i = 0; i < coef.size(); i += 4) coef[i] = 0.0f;             // zeros in some frames only
      for (int i = 0; i < n; ++i) coef[static_cast<size_t>(i * K + 5)] = 0.0f;  // a direction no frame uses
      auto start = uniform(g, static_cast<size_t>(n * w), -0.2f, 0.2f);
      for (size_t i = 0; i < start.size(); i += 7) start[i] = 0.0f;
      for (const int mode : {0, 1, 2}) {  // 0 in place, 1 a start of its own, 2 from +0
        const std::vector<float> want =
            blend_reference(mode == 2 ? std::vector<float>(start.size(), 0.0f) : start, coef, dirs, n, K, stride, w);
        for (int lvl = 0; lvl <= top; ++lvl) {
          std::vector<float> got = mode == 0 ? start : std::vector<float>(static_cast<size_t>(n * w), std::nanf(""));
          std::vector<float*> dst;
          std::vector<const float*> from, cf;
          for (int i = 0; i < n; ++i) {
            dst.push_back(got.data() + i * w);
            from.push_back(mode == 0 ? got.data() + i * w : mode == 1 ? start.data() + i * w : nullptr);
            cf.push_back(coef.data() + i * K);
          }
          flame_kernels::blend(dst.data(), from.data(), cf.data(), n, dirs.data(), stride, K, w, lvl);
          INFO("level " << lvl << ", w " << w << ", frames " << n << ", mode " << mode);
          CHECK(same_bits(got, want));
        }
      }
    }
  }
}

TEST_CASE("flame kernels: no direction used leaves the start values (or +0) as they are", "[flame][kernels]") {
  const int top = flame_kernels::level();
  const int64_t w = 100, K = 4;
  std::vector<float> dirs(static_cast<size_t>(K * w), 1.0f), coef(static_cast<size_t>(3 * K), 0.0f), start(static_cast<size_t>(3 * w));
  for (size_t i = 0; i < start.size(); ++i) start[i] = static_cast<float>(i) * 0.5f;
  for (int lvl = 0; lvl <= top; ++lvl) {
    std::vector<float> got(static_cast<size_t>(3 * w), std::nanf(""));
    float* dst[3] = {got.data(), got.data() + w, got.data() + 2 * w};
    const float* from[3] = {start.data(), nullptr, start.data() + 2 * w};
    const float* cf[3] = {coef.data(), coef.data() + K, coef.data() + 2 * K};
    flame_kernels::blend(dst, from, cf, 3, dirs.data(), w, K, w, lvl);
    INFO("level " << lvl);
    for (int64_t x = 0; x < w; ++x) {
      CHECK(got[static_cast<size_t>(x)] == start[static_cast<size_t>(x)]);
      CHECK(got[static_cast<size_t>(w + x)] == 0.0f);
      CHECK(!std::signbit(got[static_cast<size_t>(w + x)]));
      CHECK(got[static_cast<size_t>(2 * w + x)] == start[static_cast<size_t>(2 * w + x)]);
    }
  }
}

TEST_CASE("flame kernels: the skinning of unrotated joints (exact zeros in their transforms) equals the sums over every entry",
          "[flame][kernels]") {
  // An unposed head: the root's transform [I | 0], the neck's and the eyes' [I | t] (the chain
  // leaves a t of rounding size; here a sizeable one, so that a skipped t would show), the jaw rotated. The vector path skips the exact zeros; the reference
  // below adds every w · a, zeros included.
  std::mt19937 g(9);
  constexpr int J = flame_kernels::kJoints;
  for (const int64_t V : {int64_t{5}, int64_t{8}, int64_t{16}, int64_t{333}, int64_t{5023}}) {
    auto weights = uniform(g, static_cast<size_t>(J * V), 0.0f, 1.0f);
    for (size_t i = 0; i < weights.size(); i += 5) weights[i] = 0.0f;
    std::vector<double> A(J * 12, 0.0);
    for (int j = 0; j < J; ++j) A[static_cast<size_t>(j * 12)] = A[static_cast<size_t>(j * 12 + 5)] = A[static_cast<size_t>(j * 12 + 10)] = 1.0;
    for (const int j : {1, 3, 4})
      for (const int e : {3, 7, 11}) A[static_cast<size_t>(j * 12 + e)] = 1e-2 * (e - 6) * (j + 1);
    A[static_cast<size_t>(4 * 12 + 7)] = 0.0;  // one translation entry exactly zero
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int e = 0; e < 12; ++e) A[static_cast<size_t>(2 * 12 + e)] = u(g);
    A[static_cast<size_t>(2 * 12 + 1)] = -0.0;
    const auto shaped = uniform(g, static_cast<size_t>(3 * V), -0.1f, 0.1f);
    const auto offsets = uniform(g, static_cast<size_t>(3 * V), -1e-3f, 1e-3f);
    const double tr[3] = {0.0, 0.25, -0.01};
    check_skin_levels(weights, A, shaped, offsets, tr, V);
  }
}

}  // namespace LIPBENCH_UNITY_ID
