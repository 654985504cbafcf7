// SLCC's pieces (metrics/slcc.hpp) on tiny inputs with the arithmetic written here. The three
// scripts of Perceptual-3D-Talking-Head run as written check the whole metric in
// tests/metrics/slcc_eval_test.cpp.
#include <catch2/catch.hpp>

#include <cmath>
#include <set>
#include <vector>

#include "core/error.hpp"
#include "metrics/slcc.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench::metrics;
using lipbench::VertexArray;

namespace {

constexpr int64_t kV = 5023;

VertexArray still(int64_t T) { return VertexArray::from_vector(std::vector<float>(static_cast<size_t>(T * kV * 3), 0.f), T, kV); }

}  // namespace

TEST_CASE("slcc_mouth_map is extract_lip_intensity.py's list, duplicates kept", "[metrics][slcc]") {
  const auto& m = slcc_mouth_map();
  CHECK(m.size() == 254);
  CHECK(std::set<int32_t>(m.begin(), m.end()).size() == 250);
  CHECK(m.front() == 1576);
  CHECK(m.back() == 3928);
  CHECK(std::count(m.begin(), m.end(), 1590) == 2);
  CHECK(std::count(m.begin(), m.end(), 2729) == 2);
}

TEST_CASE("slcc_speech_rms: RMS of the int16 values", "[metrics][slcc]") {
  // 0.5 and -0.5 are int16 ±16384: RMS 16384. A channel mean of 1 and 2 (int16) is 1.5: 1.5/32768.
  CHECK(slcc_speech_rms({0.5f, -0.5f}) == 16384.0);
  CHECK(slcc_speech_rms({1.5f / 32768.f, 1.5f / 32768.f}) == 1.5);
  // [3, 4, 0, 0] / 32768: sqrt((9 + 16) / 4) = 2.5
  CHECK(slcc_speech_rms({3 / 32768.f, 4 / 32768.f, 0.f, 0.f}) == 2.5);
  CHECK(std::isnan(slcc_speech_rms({})));
}

TEST_CASE("slcc_lip_intensity: RMS over frame pairs of the mean displacement over mouth_map", "[metrics][slcc]") {
  SECTION("every mouth vertex moves (3, 4, 0) mm between frames 0 and 1, nothing between 1 and 2") {
    VertexArray v = still(3);
    std::vector<float> buf = v.to_vector();
    for (int64_t i = 0; i < kV; ++i) {
      for (int64_t t = 1; t < 3; ++t) {
        buf[static_cast<size_t>((t * kV + i) * 3)] = 0.003f;
        buf[static_cast<size_t>((t * kV + i) * 3 + 1)] = 0.004f;
      }
    }
    v = VertexArray::from_vector(buf, 3, kV);
    // per pair: mean 5 mm, then 0 → sqrt((25e-6 + 0) / 2)
    const double d = std::hypot(double(0.003f), double(0.004f));
    CHECK(slcc_lip_intensity(v, slcc_mouth_map()) == Approx(d / std::sqrt(2.0)).epsilon(1e-12));
  }
  SECTION("a duplicated index counts twice") {
    std::vector<float> buf(static_cast<size_t>(2 * kV * 3), 0.f);
    buf[static_cast<size_t>((kV + 1590) * 3)] = 1.f;  // vertex 1590 (listed twice) moves 1 in frame 1
    const VertexArray v = VertexArray::from_vector(buf, 2, kV);
    CHECK(slcc_lip_intensity(v, slcc_mouth_map()) == Approx(2.0 / 254).epsilon(1e-12));
    buf.assign(buf.size(), 0.f);
    buf[static_cast<size_t>((kV + 1576) * 3)] = 1.f;  // listed once
    CHECK(slcc_lip_intensity(VertexArray::from_vector(buf, 2, kV), slcc_mouth_map()) == Approx(1.0 / 254).epsilon(1e-12));
  }
  SECTION("one frame has no displacement: NaN, as numpy's mean of nothing") {
    CHECK(std::isnan(slcc_lip_intensity(still(1), slcc_mouth_map())));
  }
  SECTION("a mesh smaller than the map is refused") {
    const VertexArray small = VertexArray::from_vector(std::vector<float>(2 * 100 * 3, 0.f), 2, 100);
    CHECK_THROWS_AS(slcc_lip_intensity(small, slcc_mouth_map()), lipbench::InputError);
  }
}

TEST_CASE("parse_slcc_name: the scripts' name fields", "[metrics][slcc]") {
  SlccName a = parse_slcc_name("M035_angry_level_2_001", "M035_angry_level_2");
  CHECK(a.identity == "M035");
  CHECK(a.emotion == "angry");
  CHECK(a.level == "level_2");
  CHECK(a.clip == "001");
  // ProbTalk3D's 3D MEAD names: <subject>_<seq>_<emotion code>_<intensity code>, intensity 0 = level_1
  SlccName b = parse_slcc_name("W019_014_6_0", "W019_014_6");
  CHECK(b.identity == "W019");
  CHECK(b.emotion == "angry");
  CHECK(b.level == "level_1");
  CHECK(b.clip == "014");
  // anything else: the subject, no emotion, no level
  SlccName c = parse_slcc_name("FaceTalk_170731_00024_TA_sentence21", "FaceTalk_170731_00024_TA");
  CHECK(c.identity == "FaceTalk_170731_00024_TA");
  CHECK(c.level.empty());
  CHECK(c.emotion.empty());
  CHECK_THROWS_AS(parse_slcc_name("M035_angry_level_4_001", "x"), lipbench::InputError);
  CHECK_THROWS_AS(parse_slcc_name("M035_angry_level_0_001", "x"), lipbench::InputError);
  CHECK_THROWS_AS(parse_slcc_name("M003_001_8_0", "x"), lipbench::InputError);  // emotion code
  CHECK_THROWS_AS(parse_slcc_name("M003_001_1_3", "x"), lipbench::InputError);  // intensity code
}

TEST_CASE("pearson: r and scipy's two-sided p", "[metrics][slcc]") {
  // x = 1..4, y = 1,3,2,4: deviations (-1.5,-.5,.5,1.5), (-1.5,.5,-.5,1.5): Σxy = 4, Σx² = Σy² = 5 → r = 0.8.
  // For n = 4 (t with 2 degrees of freedom) the two-sided p is 1 − |r|.
  Pearson p = pearson({1, 2, 3, 4}, {1, 3, 2, 4});
  CHECK(p.n == 4);
  CHECK(p.r == Approx(0.8).epsilon(1e-14));
  CHECK(p.p == Approx(0.2).epsilon(1e-12));
  // n = 3: r = 0.5 (x = 0,1,2; y = 0,2,1 → Σxy = 1, Σx² = Σy² = 2); p = (4/π)·asin(sqrt((1 − r)/2)) = 4/6
  Pearson q = pearson({0, 1, 2}, {0, 2, 1});
  CHECK(q.r == Approx(0.5).epsilon(1e-14));
  CHECK(q.p == Approx(2.0 / 3).epsilon(1e-12));
  // negative r: the same p as |r|
  CHECK(pearson({1, 2, 3, 4}, {4, 2, 3, 1}).p == Approx(0.2).epsilon(1e-12));
  CHECK(std::isnan(pearson({1}, {2}).r));
  CHECK(std::isnan(pearson({1, 1, 1}, {1, 2, 3}).r));  // constant input
  CHECK(pearson({1, 2}, {3, 5}).p == 1.0);
}

TEST_CASE("slcc: identity-wise z-scores (ddof 1), dropped rows, per-level r", "[metrics][slcc]") {
  // A: speech 1,2,3 (mean 2, std 1), lip 2,4,6 (mean 4, std 2): z = (-1,0,1), (-1,0,1).
  // B: speech 10,20,30 (std 10), lip 3,1,2 (mean 2, std 1): z = (-1,0,1), (1,-1,0).
  // C: one row: std NaN (ddof 1) → dropped.
  // Overall: x = (-1,0,1,-1,0,1), y = (-1,0,1,1,-1,0): Σxy = 1, Σx² = Σy² = 4 → r = 0.25.
  auto row = [](const char* id, const char* level, double s, double l) {
    SlccRow r;
    r.name.identity = id;
    r.name.level = level;
    r.speech = s;
    r.lip = l;
    return r;
  };
  std::vector<SlccRow> rows = {row("A", "level_1", 1, 2),  row("A", "level_2", 2, 4),  row("A", "level_1", 3, 6),
                               row("B", "level_1", 10, 3), row("B", "level_2", 20, 1), row("B", "level_1", 30, 2),
                               row("C", "level_1", 5, 5)};
  const SlccResult r = slcc(rows);
  CHECK(r.overall.n == 6);
  CHECK(r.overall.r == Approx(0.25).epsilon(1e-14));
  CHECK(r.dropped == 1);
  CHECK_FALSE(rows[6].kept);
  CHECK(rows[1].z_speech == Approx(0.0).margin(1e-15));
  CHECK(rows[3].z_lip == Approx(1.0).epsilon(1e-14));
  // level_1: x = (-1,1,-1,1), y = (-1,1,1,0): Σxy = 1+1-1+0 = 1 (x mean 0), y mean 0.25:
  // Σy'² = 1.5625+0.5625+0.5625+0.0625 = 2.75, Σx² = 4 → r = 1/sqrt(11)
  REQUIRE(r.levels.count("level_1"));
  CHECK(r.levels.at("level_1").n == 4);
  CHECK(r.levels.at("level_1").r == Approx(1 / std::sqrt(11.0)).epsilon(1e-13));
  // level_2: two rows (0,0) and (0,-1): x constant → NaN
  CHECK(std::isnan(r.levels.at("level_2").r));
  CHECK(r.identities.at("C") == 1);
}

}  // namespace LIPBENCH_UNITY_ID
