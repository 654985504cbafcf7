// Runner kernels against double-precision scalar references written straight from the
// definitions (PyTorch's Conv1d, GroupNorm, LayerNorm, GELU, F.interpolate, attention).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "runner/kernels.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench::runner;

namespace {

std::vector<float> randn(size_t n, uint32_t seed, float scale = 1.0f) {
  std::mt19937 g(seed);
  std::normal_distribution<float> d(0.0f, scale);
  std::vector<float> v(n);
  for (float& x : v) x = d(g);
  return v;
}

double max_abs_diff(const std::vector<float>& a, const std::vector<double>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

/// Conv1d without padding or bias from the definition, in double: x (L × Cin, time-major),
/// W [O, Cin, K] → Lout × O.
std::vector<double> conv_reference(const std::vector<float>& x, const std::vector<float>& W, int Cin, int O, int K,
                                   int S, int Lout) {
  std::vector<double> ref(size_t(Lout) * O);
  for (int t = 0; t < Lout; ++t)
    for (int o = 0; o < O; ++o) {
      double s = 0;
      for (int i = 0; i < Cin; ++i)
        for (int k = 0; k < K; ++k) s += double(W[(size_t(o) * Cin + i) * K + k]) * x[size_t(t * S + k) * Cin + i];
      ref[size_t(t) * O + o] = s;
    }
  return ref;
}

}  // namespace

TEST_CASE("conv1d_valid equals the definition of a strided Conv1d", "[runner][kernels]") {
  for (auto [L, Cin, O, K, S] : std::vector<std::array<int, 5>>{{101, 1, 8, 10, 5}, {40, 6, 5, 3, 2}, {17, 4, 3, 2, 2}}) {
    auto x = randn(static_cast<size_t>(L) * Cin, 1);  // time-major (L, Cin)
    auto W = randn(static_cast<size_t>(O) * Cin * K, 2);
    const int Lout = conv1d_out_len(L, K, S);
    CHECK(Lout == (L - K) / S + 1);
    std::vector<float> out(static_cast<size_t>(Lout) * O);
    auto Wp = permute_conv_weight(W.data(), O, Cin, K);
    conv1d_valid(x.data(), L, Cin, Wp.data(), O, K, S, out.data());
    const auto ref = conv_reference(x, W, Cin, O, K, S, Lout);
    CHECK(max_abs_diff(out, ref) < 1e-4);
  }
  CHECK(conv1d_out_len(9, 10, 5) == 0);
  // wav2vec 2.0's feature extractor: 16000 samples → 49 frames; 65680 → 205.
  auto frames = [](int L) {
    const int k[] = {10, 3, 3, 3, 3, 2, 2}, s[] = {5, 2, 2, 2, 2, 2, 2};
    for (int l = 0; l < 7; ++l) L = conv1d_out_len(L, k[l], s[l]);
    return L;
  };
  CHECK(frames(16000) == 49);
  CHECK(frames(65680) == 205);
}

TEST_CASE("grouped same-padded conv equals the definition and drops the extra frame", "[runner][kernels]") {
  // T > the 128-frame block; the second shape is large enough to run the groups on two threads;
  // with and without a per-tap scale (weight norm's g[k]/‖v[:,:,k]‖ applied to the input).
  for (auto [T, C, G, K] : std::vector<std::array<int, 4>>{{300, 12, 3, 8}, {300, 64, 4, 16}}) {
    for (bool scaled : {false, true}) {
      const int pad = K / 2, cg = C / G;
      CAPTURE(T, C, G, K, scaled);
      auto x = randn(size_t(T) * C, 3);
      auto W = randn(size_t(C) * cg * K, 4, 0.3f);
      auto b = randn(size_t(C), 5);
      auto sc = randn(size_t(K), 9);
      const float* tap = scaled ? sc.data() : nullptr;
      std::vector<float> out(size_t(T) * C), out2(out.size());
      set_kernel_threads(1);
      conv1d_grouped_same(x.data(), T, C, W.data(), tap, b.data(), K, G, pad, T, out.data());
      set_kernel_threads(2);
      conv1d_grouped_same(x.data(), T, C, W.data(), tap, b.data(), K, G, pad, T, out2.data());
      set_kernel_threads(1);
      CHECK(out == out2);
      std::vector<double> ref(out.size());
      for (int t = 0; t < T; ++t)
        for (int o = 0; o < C; ++o) {
          const int g = o / cg;
          double s = b[size_t(o)];
          for (int i = 0; i < cg; ++i)
            for (int k = 0; k < K; ++k) {
              const int src = t + k - pad;
              const double w = double(W[(size_t(o) * cg + i) * K + k]) * (scaled ? double(sc[size_t(k)]) : 1.0);
              if (src >= 0 && src < T) s += w * x[size_t(src) * C + g * cg + i];
            }
          ref[size_t(t) * C + o] = s;
        }
      CHECK(max_abs_diff(out, ref) < 1e-4);
    }
  }
}

TEST_CASE("GroupNorm per channel and LayerNorm per row", "[runner][kernels]") {
  const int T = 50, C = 7;
  auto x = randn(size_t(T) * C, 6, 3.0f);
  for (int t = 0; t < T; ++t) x[size_t(t) * C] += 10.0f;  // a channel with a large mean
  auto g = randn(size_t(C), 7), b = randn(size_t(C), 8);
  SECTION("group norm") {
    std::vector<float> y = x;
    group_norm_per_channel(y.data(), T, C, g.data(), b.data(), 1e-5f);
    std::vector<double> ref(y.size());
    for (int c = 0; c < C; ++c) {
      double m = 0, v = 0;
      for (int t = 0; t < T; ++t) m += x[size_t(t) * C + c];
      m /= T;
      for (int t = 0; t < T; ++t) v += (x[size_t(t) * C + c] - m) * (x[size_t(t) * C + c] - m);
      v /= T;
      for (int t = 0; t < T; ++t) ref[size_t(t) * C + c] = (x[size_t(t) * C + c] - m) / std::sqrt(v + 1e-5) * g[size_t(c)] + b[size_t(c)];
    }
    CHECK(max_abs_diff(y, ref) < 1e-5);
  }
  SECTION("layer norm") {
    std::vector<float> y(x.size());
    layer_norm_rows(x.data(), T, C, g.data(), b.data(), 1e-5f, y.data());
    std::vector<double> ref(y.size());
    for (int t = 0; t < T; ++t) {
      double m = 0, v = 0;
      for (int c = 0; c < C; ++c) m += x[size_t(t) * C + c];
      m /= C;
      for (int c = 0; c < C; ++c) v += (x[size_t(t) * C + c] - m) * (x[size_t(t) * C + c] - m);
      v /= C;
      for (int c = 0; c < C; ++c) ref[size_t(t) * C + c] = (x[size_t(t) * C + c] - m) / std::sqrt(v + 1e-5) * g[size_t(c)] + b[size_t(c)];
    }
    CHECK(max_abs_diff(y, ref) < 1e-5);
  }
}

TEST_CASE("GELU is the erf form within float precision", "[runner][kernels]") {
  // The kernel's erf (Abramowitz & Stegun 7.1.26, |error| ≤ 1.5e-7) against libm's erf in double,
  // over [-12, 12] (both tails: erf saturates, e^{-z²} underflows).
  std::vector<float> x;
  for (int i = -2400; i <= 2400; ++i) x.push_back(static_cast<float>(i) * 0.005f);
  std::vector<double> ref;
  for (float v : x) ref.push_back(0.5 * v * (1.0 + std::erf(v / std::sqrt(2.0))));
  std::vector<float> y = x;
  gelu(y.data(), y.size());
  double worst = 0;
  for (size_t i = 0; i < x.size(); ++i)
    worst = std::max(worst, std::abs(y[i] - ref[i]) / std::max(1.0, std::abs(double(x[i]))));
  CHECK(worst < 2e-7);
  std::vector<float> one{1.0f};
  gelu(one.data(), 1);
  CHECK(one[0] == Approx(0.8413447460685429).epsilon(2e-7));  // Φ(1)
  std::vector<float> z{0.0f, -30.0f, 30.0f};
  gelu(z.data(), 3);
  CHECK(z[0] == 0.0f);
  CHECK(z[1] == Approx(0.0).margin(1e-30));
  CHECK(z[2] == 30.0f);
}

TEST_CASE("linear interpolation with align_corners", "[runner][kernels]") {
  // Hand-worked: 3 frames → 5 frames, scale (3−1)/(5−1) = 0.5: src 0, .5, 1, 1.5, 2.
  std::vector<float> x{0.0f, 10.0f, 2.0f, 20.0f, 6.0f, 60.0f};  // (3, 2)
  std::vector<float> y(10);
  interpolate_linear(x.data(), 3, 2, 5, y.data());
  std::vector<float> want{0, 10, 1, 15, 2, 20, 4, 40, 6, 60};
  for (size_t i = 0; i < want.size(); ++i) CHECK(y[i] == Approx(want[i]).margin(1e-6));
  // One output frame takes the first input frame (scale 0).
  std::vector<float> one(2);
  interpolate_linear(x.data(), 3, 2, 1, one.data());
  CHECK(one[0] == 0.0f);
  CHECK(one[1] == 10.0f);
  // int(205 / 50 * 30) = 122 (not floor(3·205/5) = 123): the motion-rate length of docs/MODEL.md.
  CHECK(static_cast<int>(205.0 / 50.0 * 30.0) == 122);
}

TEST_CASE("blocked multi-head attention equals softmax(QKᵀ)V per head", "[runner][kernels]") {
  for (int T : {5, 300}) {  // 300 spans two query blocks
    const int H = 12, heads = 3, hd = 4;
    auto q = randn(size_t(T) * H, 9, 0.5f), k = randn(size_t(T) * H, 10), v = randn(size_t(T) * H, 11);
    std::vector<float> out(size_t(T) * H);
    attention(q.data(), k.data(), v.data(), T, H, heads, out.data());
    std::vector<double> ref(out.size());
    for (int h = 0; h < heads; ++h)
      for (int i = 0; i < T; ++i) {
        std::vector<double> s(static_cast<size_t>(T));
        double mx = -1e300, sum = 0;
        for (int j = 0; j < T; ++j) {
          double d = 0;
          for (int e = 0; e < hd; ++e) d += double(q[size_t(i) * H + h * hd + e]) * k[size_t(j) * H + h * hd + e];
          s[size_t(j)] = d;
          mx = std::max(mx, d);
        }
        for (double& z : s) sum += (z = std::exp(z - mx));
        for (int e = 0; e < hd; ++e) {
          double o = 0;
          for (int j = 0; j < T; ++j) o += s[size_t(j)] / sum * v[size_t(j) * H + h * hd + e];
          ref[size_t(i) * H + h * hd + e] = o;
        }
      }
    CHECK(max_abs_diff(out, ref) < 1e-5);
  }
}

TEST_CASE("linear and gemm results do not depend on the thread count", "[runner][kernels]") {
  const int T = 257, in = 300, out = 800;  // three column chunks (384, 384, 32) over two threads
  auto x = randn(size_t(T) * in, 12), W = randn(size_t(out) * in, 13), b = randn(size_t(out), 14);
  std::vector<float> y1(size_t(T) * out), y2(y1.size());
  set_kernel_threads(1);
  linear(x.data(), T, in, W.data(), b.data(), out, y1.data());
  set_kernel_threads(2);
  linear(x.data(), T, in, W.data(), b.data(), out, y2.data());
  set_kernel_threads(1);
  CHECK(y1 == y2);
  std::vector<double> ref(y1.size());
  for (int t = 0; t < T; ++t)
    for (int o = 0; o < out; ++o) {
      double s = b[size_t(o)];
      for (int i = 0; i < in; ++i) s += double(x[size_t(t) * in + i]) * W[size_t(o) * in + i];
      ref[size_t(t) * out + o] = s;
    }
  CHECK(max_abs_diff(y1, ref) < 1e-3);
}

namespace {
// The feature extractor straight from the definitions, in double: Conv1d (no bias) per layer,
// GroupNorm with one group per channel after layer 0 (population variance), exact GELU.
std::vector<double> conv_stack_reference(const std::vector<float>& x, const std::vector<std::vector<float>>& W,
                                         const std::vector<int>& dims, const std::vector<int>& ks,
                                         const std::vector<int>& ss, const std::vector<float>& g,
                                         const std::vector<float>& b, int& frames) {
  std::vector<double> cur(x.begin(), x.end());
  int L = int(x.size()), cin = 1;
  for (size_t l = 0; l < dims.size(); ++l) {
    const int O = dims[l], K = ks[l], S = ss[l], Lo = (L - K) / S + 1;
    std::vector<double> y(size_t(Lo) * O, 0.0);
    for (int t = 0; t < Lo; ++t)
      for (int o = 0; o < O; ++o) {
        double s = 0;
        for (int i = 0; i < cin; ++i)
          for (int k = 0; k < K; ++k) s += double(W[l][(size_t(o) * cin + i) * K + k]) * cur[size_t(t * S + k) * cin + i];
        y[size_t(t) * O + o] = s;
      }
    if (l == 0)
      for (int o = 0; o < O; ++o) {
        double m = 0, v = 0;
        for (int t = 0; t < Lo; ++t) m += y[size_t(t) * O + o];
        m /= Lo;
        for (int t = 0; t < Lo; ++t) v += (y[size_t(t) * O + o] - m) * (y[size_t(t) * O + o] - m);
        v /= Lo;
        for (int t = 0; t < Lo; ++t) y[size_t(t) * O + o] = (y[size_t(t) * O + o] - m) / std::sqrt(v + 1e-5) * g[size_t(o)] + b[size_t(o)];
      }
    for (double& z : y) z = 0.5 * z * (1.0 + std::erf(z / std::sqrt(2.0)));
    cur = std::move(y);
    L = Lo;
    cin = O;
  }
  frames = L;
  return cur;
}
}  // namespace

TEST_CASE("the chunked feature extractor equals the whole-sequence definition, for any thread count",
          "[runner][kernels]") {
  // wav2vec 2.0's kernels and strides with narrow layers; lengths give a single output frame, fewer
  // frames than one chunk, one chunk plus a remainder, and layer-0 outputs spanning several blocks
  // of the GroupNorm statistics (2 048 frames each) with a partial last block.
  const std::vector<int> dims{6, 5, 5, 4, 4, 3, 3}, ks{10, 3, 3, 3, 3, 2, 2}, ss{5, 2, 2, 2, 2, 2, 2};
  std::vector<std::vector<float>> W, Wp;
  int cin = 1;
  for (size_t l = 0; l < dims.size(); ++l) {
    W.push_back(randn(size_t(dims[l]) * cin * ks[l], 40 + uint32_t(l), 0.6f));
    Wp.push_back(permute_conv_weight(W.back().data(), dims[l], cin, ks[l]));
    cin = dims[l];
  }
  auto g = randn(size_t(dims[0]), 50), b = randn(size_t(dims[0]), 51);
  ConvStack s;
  for (auto& w : Wp) s.weights.push_back(w.data());
  s.dims = dims;
  s.kernels = ks;
  s.strides = ss;
  s.gn_gamma = g.data();
  s.gn_beta = b.data();
  for (int n : {400, 719, 5000, 5440 + 320 * 7, 33000}) {
    auto x = randn(size_t(n), 60 + uint32_t(n));
    for (int i = 0; i < n; ++i) x[size_t(i)] += 0.5f * std::sin(float(i) * 0.01f);  // a channel mean that drifts
    int frames = 0;
    const auto ref = conv_stack_reference(x, W, dims, ks, ss, g, b, frames);
    CAPTURE(n, frames);
    REQUIRE(conv_stack_frames(s, n) == frames);
    std::vector<float> y1(ref.size()), y2(ref.size());
    set_kernel_threads(1);
    conv_feature_extractor(x.data(), n, s, y1.data());
    set_kernel_threads(2);
    conv_feature_extractor(x.data(), n, s, y2.data());
    set_kernel_threads(1);
    CHECK(y1 == y2);
    CHECK(max_abs_diff(y1, ref) < 2e-5);
  }
  CHECK(conv_stack_frames(s, 399) == 0);
}

TEST_CASE("conv1d_valid with a parallel im2col copy equals the single-thread result and the definition",
          "[runner][kernels]") {
  // Large enough (999 windows of 192 floats) for the window copy to run on two threads; the copy
  // goes into a per-thread scratch buffer that is reused between calls.
  const int L = 2000, Cin = 64, O = 24, K = 3, S = 2;
  auto x = randn(size_t(L) * Cin, 21), W = randn(size_t(O) * Cin * K, 22, 0.2f);
  const auto Wp = permute_conv_weight(W.data(), O, Cin, K);
  const int Lout = conv1d_out_len(L, K, S);
  std::vector<float> y1(size_t(Lout) * O), y2(y1.size()), y3(y1.size());
  set_kernel_threads(1);
  conv1d_valid(x.data(), L, Cin, Wp.data(), O, K, S, y1.data());
  set_kernel_threads(2);
  conv1d_valid(x.data(), L, Cin, Wp.data(), O, K, S, y2.data());
  conv1d_valid(x.data(), L, Cin, Wp.data(), O, K, S, y3.data());  // the reused scratch
  set_kernel_threads(1);
  CHECK(y1 == y2);
  CHECK(y2 == y3);
  const auto ref = conv_reference(x, W, Cin, O, K, S, Lout);
  CHECK(max_abs_diff(y2, ref) < 1e-4);
}

TEST_CASE("freed activation blocks are reused for requests of about their size only", "[runner][kernels]") {
  // alloc_floats rounds large requests to 2 MiB and keeps freed blocks (kernels.hpp): a request of
  // the same rounded size gets the freed block back; a request that no kept block fits (one would
  // waste more than an eighth, at least 2 MiB, of it) releases them all and gets a fresh block;
  // small requests never touch the pool; at most 256 MiB are kept.
  // (An odd size, 74 MiB, that no other test in this binary leaves in the pool.)
  constexpr size_t kMiB = size_t(1) << 20;
  float* a = alloc_floats(74 * kMiB / sizeof(float));
  a[0] = 1.0f;
  a[74 * kMiB / sizeof(float) - 1] = 2.0f;  // the whole request is usable
  free_floats(a);
  CHECK(cached_block_bytes() >= 74 * kMiB);
  float* b = alloc_floats(73 * kMiB / sizeof(float) + 1);  // rounds to 74 MiB: the same block
  CHECK(b == a);
  float* c = alloc_floats(74 * kMiB / sizeof(float));  // b is in use: a new block
  CHECK(c != b);
  free_floats(b);
  free_floats(c);
  CHECK(cached_block_bytes() >= 148 * kMiB);
  // A 30 MiB request would waste 44 MiB of either kept block: they are released, and the
  // request gets a fresh block.
  float* d = alloc_floats(30 * kMiB / sizeof(float));
  CHECK(cached_block_bytes() == 0);
  float* e = alloc_floats(8);  // small: malloc, freed by free_floats as well
  e[7] = 3.0f;
  free_floats(e);
  CHECK(cached_block_bytes() == 0);
  free_floats(d);
  CHECK(cached_block_bytes() == 30 * kMiB);
  free_floats(nullptr);
  // The cap: ten 30 MiB blocks live at once, all freed: 256 MiB at most are kept, and blocks
  // handed out again are never a pointer still in use.
  std::vector<float*> big;
  for (int i = 0; i < 10; ++i) big.push_back(alloc_floats(30 * kMiB / sizeof(float)));
  for (size_t i = 0; i < big.size(); ++i)
    for (size_t j = i + 1; j < big.size(); ++j) CHECK(big[i] != big[j]);
  for (float* p : big) free_floats(p);
  CHECK(cached_block_bytes() == 240 * kMiB);  // 8 of the 10 fit under the cap
  std::vector<float*> again;
  for (int i = 0; i < 10; ++i) again.push_back(alloc_floats(30 * kMiB / sizeof(float)));
  for (size_t i = 0; i < again.size(); ++i)
    for (size_t j = i + 1; j < again.size(); ++j) CHECK(again[i] != again[j]);
  for (float* p : again) free_floats(p);
}

TEST_CASE("the conv weight permutation is [O, K, Cin] of PyTorch's [O, Cin, K], for any thread count",
          "[runner][kernels]") {
  // Large enough (512 × 512 × 3, as wav2vec 2.0's) for the copy to be split between threads.
  const int O = 512, Cin = 512, K = 3;
  const auto W = randn(size_t(O) * Cin * K, 41);
  for (int threads : {1, 2}) {
    set_kernel_threads(threads);
    const auto p = permute_conv_weight(W.data(), O, Cin, K);
    REQUIRE(p.size() == W.size());
    size_t wrong = 0;
    for (int o = 0; o < O; ++o)
      for (int i = 0; i < Cin; ++i)
        for (int k = 0; k < K; ++k)
          wrong += p[(size_t(o) * K + k) * Cin + i] != W[(size_t(o) * Cin + i) * K + k] ? 1 : 0;
    CHECK(wrong == 0);
  }
  set_kernel_threads(1);
}

TEST_CASE("advise_huge_pages marks the 2 MiB-aligned interior of a block for transparent huge pages",
          "[runner][kernels]") {
  // The kernel lists the advice as the "hg" VmFlag of the mapping in /proc/self/smaps.
  constexpr size_t kMiB = size_t(1) << 20;
  std::vector<float> v;
  v.reserve(9 * kMiB / sizeof(float));  // malloc maps a block this large on its own
  advise_huge_pages(v.data(), 9 * kMiB);
  const uintptr_t a = reinterpret_cast<uintptr_t>(v.data());
  const uintptr_t inside = (a + 2 * kMiB - 1) / (2 * kMiB) * (2 * kMiB) + kMiB;  // within the interior
  std::ifstream smaps("/proc/self/smaps");
  REQUIRE(smaps.good());
  std::string line, flags;
  bool in_range = false;
  while (std::getline(smaps, line)) {
    unsigned long lo = 0, hi = 0;
    char dash = 0;
    std::istringstream head(line);
    if (line.find("VmFlags:") == 0) {
      if (in_range) flags = line;
      in_range = false;
    } else if (head >> std::hex >> lo >> dash >> hi && dash == '-' && line.find(':') > line.find(' ')) {
      in_range = lo <= inside && inside < hi;
    }
  }
  INFO(flags);
  CHECK((" " + flags + " ").find(" hg ") != std::string::npos);
  // Advice is never fatal: a null or small block is a no-op.
  advise_huge_pages(nullptr, 0);
  float small[16];
  advise_huge_pages(small, sizeof small);
}

}  // namespace LIPBENCH_UNITY_ID
