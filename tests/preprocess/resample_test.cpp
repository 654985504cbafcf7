// Tests of preprocess/resample.hpp: stride against numpy's [::k], linear resampling against
// numpy's np.interp on every coordinate, the output-length rule and the length reconciliation on
// hand-worked cases.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <numbers>
#include <tuple>
#include <vector>
#include <sstream>

#include "core/error.hpp"
#include "io/npy.hpp"
#include "preprocess/resample.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::preprocess;

namespace {

/// A deterministic T×V×3 sequence with smooth and rough components (not linear in time, so
/// interpolation errors would show).
VertexArray make_seq(int64_t T, int64_t V) {
  std::vector<float> buf(static_cast<size_t>(T * V * 3));
  uint64_t x = 12345;
  for (int64_t t = 0; t < T; ++t)
    for (int64_t c = 0; c < V * 3; ++c) {
      x = x * 6364136223846793005ULL + 1442695040888963407ULL;
      const double noise = static_cast<double>(x >> 40) / static_cast<double>(1ULL << 24) - 0.5;
      buf[static_cast<size_t>(t * V * 3 + c)] =
          static_cast<float>(0.1 * std::sin(0.37 * static_cast<double>(t) + static_cast<double>(c)) + 0.01 * noise);
    }
  return VertexArray::from_vector(std::move(buf), T, V);
}

// numpy reference: np.interp per coordinate, output length from the documented formula computed
// with Python's exact fractions.
const char* kInterpScript = R"PY(
import sys
from fractions import Fraction
import numpy as np
src, dst, fin, fout = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
g = np.load(src).astype(np.float64)
T = g.shape[0]
L = int((T - 1) * Fraction(fout) / Fraction(fin)) + 1
xp = np.arange(T) / float(fin)
x = np.arange(L) / float(fout)
out = np.empty((L,) + g.shape[1:], np.float64)
flat = g.reshape(T, -1)
o = out.reshape(L, -1)
for c in range(flat.shape[1]):
    o[:, c] = np.interp(x, xp, flat[:, c])
np.save(dst, out.astype(np.float32))
)PY";

std::vector<float> numpy_interp(const VertexArray& v, const std::string& fin, const std::string& fout,
                                int64_t& frames_out) {
  test::ScratchDir dir("interp");
  const std::vector<float> data = v.to_vector();
  io::write_npy(dir / "in.npy", data.data(), {v.frames, v.vertices, 3});
  {
    std::ofstream(dir / "interp.py") << kInterpScript;
  }
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + (dir / "interp.py") + " " + (dir / "in.npy") + " " +
                     (dir / "out.npy") + " " + fin + " " + fout);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  io::NdArray a = io::read_npy(dir / "out.npy");
  frames_out = a.shape[0];
  return a.to_float();
}

}  // namespace

TEST_CASE("stride_fps is numpy's [::k] for integer ratios", "[preprocess][resample]") {
  const VertexArray g = make_seq(121, 4);
  const std::vector<std::tuple<double, double, int64_t>> cases = {
      {60.0, 30.0, 2}, {60.0, 20.0, 3}, {30.0, 30.0, 1}, {59.94, 29.97, 2}};
  for (auto [in, out, k] : cases) {
    INFO(in << " -> " << out);
    CHECK(integer_fps_ratio(in, out) == k);
    VertexArray s = stride_fps(g, in, out);
    REQUIRE(s.frames == (121 + k - 1) / k);  // len(range(0, 121, k))
    for (int64_t t = 0; t < s.frames; ++t)
      for (int64_t c = 0; c < 12; ++c) REQUIRE(s.frame(t)[c] == g.frame(t * k)[c]);
    CHECK(s.data == g.data);  // a view, not a copy
  }
}

TEST_CASE("stride_fps refuses non-integer ratios and bad rates", "[preprocess][resample]") {
  const VertexArray g = make_seq(10, 2);
  CHECK(integer_fps_ratio(25, 30) == 0);
  CHECK(integer_fps_ratio(30, 60) == 0);
  CHECK(integer_fps_ratio(60, 25) == 0);
  CHECK_THROWS_WITH(stride_fps(g, 25, 30), Catch::Contains("not an integer") && Catch::Contains("linear"));
  CHECK_THROWS_AS(stride_fps(g, 30, 60), InputError);
  CHECK_THROWS_AS(stride_fps(g, 0, 30), InputError);
  CHECK_THROWS_AS(stride_fps(g, 60, -30), InputError);
  CHECK_THROWS_AS(stride_fps(g, std::nan(""), 30), InputError);
}

TEST_CASE("resampled_length is floor((T-1)*out/in)+1 (hand-worked)", "[preprocess][resample]") {
  CHECK(resampled_length(0, 25, 30) == 0);
  CHECK(resampled_length(1, 25, 30) == 1);
  CHECK(resampled_length(100, 25, 30) == 119);  // floor(99·1.2) + 1 = 118 + 1
  CHECK(resampled_length(120, 30, 25) == 100);  // floor(119·5/6 = 99.17) + 1
  CHECK(resampled_length(6, 25, 30) == 7);      // floor(5·1.2 = 6) + 1: the end time 0.2 s is hit exactly
  CHECK(resampled_length(121, 60, 30) == 61);   // same as [::2]
  CHECK(resampled_length(10, 30, 60) == 19);    // floor(9·2) + 1
  CHECK(resampled_length(1001, 29.97, 30) == 1002);  // floor(1000·1.001001 = 1001.001) + 1
  CHECK_THROWS_AS(resampled_length(-1, 25, 30), InputError);
  CHECK_THROWS_AS(resampled_length(5, 0, 30), InputError);
}

TEST_CASE("resample_fps matches np.interp on every coordinate", "[preprocess][resample]") {
  const VertexArray g = make_seq(53, 5);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"25", "30"}, {"30", "25"}, {"30", "60"}, {"60", "25"}, {"24", "30"}, {"29.97", "60"}, {"60", "30"}};
  for (const auto& [fin, fout] : cases) {
    INFO(fin << " -> " << fout);
    int64_t L = 0;
    const std::vector<float> exp = numpy_interp(g, fin, fout, L);
    VertexArray r = resample_fps(g, std::stod(fin), std::stod(fout));
    REQUIRE(r.frames == L);
    REQUIRE(r.vertices == g.vertices);
    double worst = 0;
    for (int64_t t = 0; t < L; ++t)
      for (int64_t c = 0; c < 15; ++c)
        worst = std::max(worst, std::abs(static_cast<double>(r.frame(t)[c]) - exp[static_cast<size_t>(t * 15 + c)]));
    CHECK(worst <= 1e-7);  // float32 rounding of values ~0.1
  }
}

TEST_CASE("resample_fps at an integer ratio equals the stride", "[preprocess][resample]") {
  const VertexArray g = make_seq(40, 3);
  VertexArray a = resample_fps(g, 60, 30), b = stride_fps(g, 60, 30);
  REQUIRE(a.frames == b.frames);
  for (int64_t t = 0; t < a.frames; ++t)
    for (int64_t c = 0; c < 9; ++c) REQUIRE(a.frame(t)[c] == b.frame(t)[c]);
  VertexArray one = resample_fps(make_seq(1, 2), 25, 30);
  CHECK(one.frames == 1);
}

TEST_CASE("resample_audio gives round(n * 16000 / rate) samples and keeps a tone", "[preprocess][resample]") {
  io::Audio a;
  a.sample_rate = 22050;
  const int n = 22050;  // 1 s of a 440 Hz tone
  for (int i = 0; i < n; ++i) a.samples.push_back(static_cast<float>(0.5 * std::sin(2 * std::numbers::pi * 440.0 * i / 22050.0)));
  io::Audio b = resample_audio(a);
  CHECK(b.sample_rate == 16000);
  CHECK(b.samples.size() == 16000);
  // away from the edges the resampled tone is the tone at 16 kHz
  double worst = 0;
  for (int i = 2000; i < 14000; ++i)
    worst = std::max(worst, std::abs(b.samples[static_cast<size_t>(i)] - 0.5 * std::sin(2 * std::numbers::pi * 440.0 * i / 16000.0)));
  CHECK(worst < 1e-3);
  CHECK_THROWS_AS(resample_audio(a, 0), InputError);
}

TEST_CASE("reconcile_lengths: hand-worked cases", "[preprocess][resample]") {
  struct Case {
    int64_t frames;
    double fps;
    int64_t samples;
    int rate;
    int64_t audio_frames, kept, dropped, samples_kept, samples_dropped;
  };
  const Case cases[] = {
      // 36750 samples at 22050 Hz = 5/3 s = exactly 100 frames at 60 fps
      {100, 60, 36750, 22050, 100, 100, 0, 36750, 0},
      // 20 frames more than the audio: dropped from the end
      {120, 60, 36750, 22050, 100, 100, 20, 36750, 0},
      // audio longer: floor(90·22050/60) = 33075 samples kept
      {90, 60, 36750, 22050, 100, 90, 0, 33075, 3675},
      // one sample short of 100 frames: floor(36749·60/22050 = 99.997) = 99; floor(99·367.5) = 36382
      {100, 60, 36749, 22050, 99, 99, 1, 36382, 367},
      // 16 kHz at 30 fps: floor(48100·30/16000 = 90.19) = 90, 90 frames = 48000 samples
      {95, 30, 48100, 16000, 90, 90, 5, 48000, 100},
      // non-integer fps: floor(16000·29.97/16000) = 29; floor(29·16000/29.97 = 15482.15) = 15482
      {40, 29.97, 16000, 16000, 29, 29, 11, 15482, 518},
      // no audio: nothing kept
      {10, 60, 0, 16000, 0, 0, 10, 0, 0},
      // no frames: no audio kept either
      {0, 60, 16000, 16000, 60, 0, 0, 0, 16000},
  };
  for (const Case& c : cases) {
    INFO(c.frames << " frames @" << c.fps << ", " << c.samples << " samples @" << c.rate);
    LengthReconciliation r = reconcile_lengths(c.frames, c.fps, c.samples, c.rate);
    CHECK(r.audio_frames == c.audio_frames);
    CHECK(r.frames_kept == c.kept);
    CHECK(r.frames_dropped == c.dropped);
    CHECK(r.samples_kept == c.samples_kept);
    CHECK(r.samples_dropped == c.samples_dropped);
    nlohmann::json j = r.to_json();
    CHECK(j["frames_dropped"] == c.dropped);
    CHECK(j["samples_dropped"] == c.samples_dropped);
    CHECK(j["policy"].get<std::string>().find("min(frames") != std::string::npos);
  }
  CHECK_THROWS_AS(reconcile_lengths(10, 0, 100, 16000), InputError);
  CHECK_THROWS_AS(reconcile_lengths(10, 60, 100, 0), InputError);
  CHECK_THROWS_AS(reconcile_lengths(-1, 60, 100, 16000), InputError);
  CHECK_THROWS_AS(reconcile_lengths(10, 60, -5, 16000), InputError);
}

TEST_CASE("reconcile_sequence trims vertices and audio in place", "[preprocess][resample]") {
  Sequence s;
  s.fps = 60;
  s.vertices = make_seq(120, 2);
  s.sample_rate = 22050;
  s.audio.assign(36750, 0.25f);
  const float* first = s.vertices.data;
  LengthReconciliation r = reconcile_sequence(s);
  CHECK(r.frames_dropped == 20);
  CHECK(s.vertices.frames == 100);
  CHECK(s.vertices.data == first);
  CHECK(s.audio.size() == 36750);

  Sequence q;
  q.fps = 30;
  q.vertices = make_seq(10, 1);
  LengthReconciliation r2 = reconcile_sequence(q);  // no audio: untouched
  CHECK(r2.frames_kept == 10);
  CHECK(q.vertices.frames == 10);
}

}  // namespace LIPBENCH_UNITY_ID
