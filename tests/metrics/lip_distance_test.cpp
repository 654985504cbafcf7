// Lip distance curves from a vertex pair and from barycentric landmarks.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "metrics/lip_distance.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::InputError;
using lipbench::LipPair;
using lipbench::VertexArray;
using namespace lipbench::metrics;

namespace {

// T=2, V=3. Frame 0: v0 = (0,0,0), v1 = (0.001,0,0), v2 = (0.003,0.004,0).
//           Frame 1: v0 = (0,0.01,0), v1 = (0,0,0.002), v2 = (0,0,0).
VertexArray tiny() {
  return VertexArray::from_vector({0, 0, 0, 0.001f, 0, 0, 0.003f, 0.004f, 0,  //
                                   0, 0.01f, 0, 0, 0, 0.002f, 0, 0, 0},
                                  2, 3);
}

}  // namespace

TEST_CASE("lip distance of a vertex pair, in mm", "[metrics][lip_distance]") {
  // (0,2): frame 0 ‖(0,0,0) − (0.003,0.004,0)‖ = 0.005 m = 5 mm; frame 1 ‖(0,0.01,0)‖ = 10 mm.
  auto d = lip_distance_mm(tiny(), LipPair{0, 2});
  REQUIRE(d.size() == 2);
  CHECK(d[0] == Approx(5.0).epsilon(1e-6));
  CHECK(d[1] == Approx(10.0).epsilon(1e-6));
  // (1,0): frame 0 1 mm; frame 1 ‖(0,−0.01,0.002)‖ = sqrt(1.04e-4) m = 10.198039 mm.
  auto e = lip_distance_mm(tiny(), LipPair{1, 0});
  CHECK(e[0] == Approx(1.0).epsilon(1e-6));
  CHECK(e[1] == Approx(std::sqrt(1.04e-4) * 1000).epsilon(1e-6));
  // Symmetric in the pair.
  CHECK(lip_distance_mm(tiny(), LipPair{2, 0}) == d);
}

TEST_CASE("lip distance follows strided views", "[metrics][lip_distance]") {
  auto d = lip_distance_mm(tiny().every(2), LipPair{0, 2});
  REQUIRE(d.size() == 1);
  CHECK(d[0] == Approx(5.0).epsilon(1e-6));
}

TEST_CASE("lip pair outside the mesh is an InputError", "[metrics][lip_distance]") {
  CHECK_THROWS_WITH(lip_distance_mm(tiny(), LipPair{0, 3}), Catch::Contains("lower vertex 3 is outside [0, 3)"));
  CHECK_THROWS_WITH(lip_distance_mm(tiny(), LipPair{-1, 0}), Catch::Contains("upper vertex -1"));
}

TEST_CASE("barycentric landmarks", "[metrics][lip_distance]") {
  std::vector<std::array<int32_t, 3>> faces{{0, 1, 2}, {2, 1, 0}};
  // Landmark 0 on face 0 with b = (0.5, 0.25, 0.25); landmark 1 on face 1 with b = (1, 0, 0) = v2.
  auto lm = landmarks_from_embedding(faces, {0, 1}, {0.5, 0.25, 0.25, 1.0, 0.0, 0.0});
  REQUIRE(lm.size() == 2);
  CHECK(lm[1].vertices == std::array<int32_t, 3>{2, 1, 0});
  CHECK(lm[0].bary == std::array<double, 3>{0.5, 0.25, 0.25});
  // Frame 0: l0 = 0.25·(0.001,0,0) + 0.25·(0.003,0.004,0) = (0.001, 0.001, 0); l1 = (0.003,0.004,0).
  //          ‖(−0.002, −0.003, 0)‖ = sqrt(13)·1e-3 m = 3.6055513 mm.
  // Frame 1: l0 = 0.5·(0,0.01,0) + 0.25·(0,0,0.002) = (0, 0.005, 0.0005); l1 = (0,0,0).
  //          ‖·‖ = sqrt(25.25)·1e-3 m = 5.0249378 mm.
  auto d = lip_distance_mm(tiny(), lm[0], lm[1]);
  REQUIRE(d.size() == 2);
  CHECK(d[0] == Approx(std::sqrt(13.0)).epsilon(1e-6));
  CHECK(d[1] == Approx(std::sqrt(25.25)).epsilon(1e-6));
  // A landmark with b = (1,0,0) is its vertex: same curve as the vertex pair.
  Landmark v0{{0, 1, 2}, {1, 0, 0}}, v2{{2, 0, 1}, {1, 0, 0}};
  auto same = lip_distance_mm(tiny(), v0, v2);
  auto pair = lip_distance_mm(tiny(), LipPair{0, 2});
  CHECK(same[0] == Approx(pair[0]).epsilon(1e-12));
  CHECK(same[1] == Approx(pair[1]).epsilon(1e-12));
}

TEST_CASE("Imitator picks landmarks 45 and 49 (0-based) of the static embedding", "[metrics][lip_distance]") {
  CHECK(kImitatorUpperLipLandmark == 45);
  CHECK(kImitatorLowerLipLandmark == 49);
  CHECK(kFlameUpperLipVertex == 3533);
  CHECK(kFlameLowerLipVertex == 3509);
  std::vector<std::array<int32_t, 3>> faces;
  std::vector<int64_t> idx;
  std::vector<double> b;
  for (int i = 0; i < 51; ++i) {
    faces.push_back({i, i + 1, i + 2});
    idx.push_back(50 - i);  // landmark i sits on face 50 − i
    b.insert(b.end(), {0.2, 0.3, 0.5});
  }
  auto lm = landmarks_from_embedding(faces, idx, b);
  auto [up, lo] = imitator_lip_landmarks(lm);
  CHECK(up.vertices == std::array<int32_t, 3>{5, 6, 7});  // face 50 − 45 = 5
  CHECK(lo.vertices == std::array<int32_t, 3>{1, 2, 3});  // face 50 − 49 = 1
  auto [u2, l2] = imitator_lip_landmarks(lm, 0, 50);
  CHECK(u2.vertices == std::array<int32_t, 3>{50, 51, 52});
  CHECK(l2.vertices == std::array<int32_t, 3>{0, 1, 2});
  lm.resize(40);
  CHECK_THROWS_WITH(imitator_lip_landmarks(lm), Catch::Contains("lip landmarks: landmark 45 is outside [0, 40)"));
}

TEST_CASE("malformed landmark embeddings are rejected", "[metrics][lip_distance]") {
  std::vector<std::array<int32_t, 3>> faces{{0, 1, 2}};
  CHECK_THROWS_WITH(landmarks_from_embedding(faces, {1}, {1, 0, 0}), Catch::Contains("landmark 0: face index 1 is outside [0, 1)"));
  CHECK_THROWS_WITH(landmarks_from_embedding(faces, {-1}, {1, 0, 0}), Catch::Contains("face index -1"));
  CHECK_THROWS_WITH(landmarks_from_embedding(faces, {0, 0}, {1, 0, 0}), Catch::Contains("expected 6"));
  CHECK_THROWS_WITH(landmarks_from_embedding(faces, {0}, {1, std::numeric_limits<double>::quiet_NaN(), 0}),
                    Catch::Contains("not finite"));
  std::vector<std::array<int32_t, 3>> bad{{0, -4, 2}};
  CHECK_THROWS_WITH(landmarks_from_embedding(bad, {0}, {1, 0, 0}), Catch::Contains("negative vertex -4"));
  // A landmark on a vertex the sequence does not have.
  Landmark far{{0, 1, 7}, {0.2, 0.3, 0.5}}, ok{{0, 1, 2}, {1, 0, 0}};
  CHECK_THROWS_WITH(lip_distance_mm(tiny(), far, ok), Catch::Contains("upper lip landmark: uses vertex 7"));
  CHECK_THROWS_WITH(lip_distance_mm(tiny(), ok, far), Catch::Contains("lower lip landmark"));
}

}  // namespace LIPBENCH_UNITY_ID
