// Every metric dialect of METRICS.md on hand-worked arrays, property tests, and the one-pass
// scorer (sequence_scorer.hpp) against the standalone functions.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "core/error.hpp"
#include "metrics/sequence_scorer.hpp"
#include "metrics/fdd.hpp"
#include "metrics/frame_kernels.hpp"
#include "metrics/lip_sync.hpp"
#include "metrics/lve.hpp"
#include "metrics/per_vertex_error.hpp"
#include "metrics/velocity.hpp"
#include "metrics/vertex_error.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::InputError;
using lipbench::LipPair;
using lipbench::VertexArray;
using namespace lipbench::metrics;

namespace {

// ---- The hand-worked case: T = 2, V = 3, L = {0, 1}, U = {1, 2}, lip pair (0, 1).
// G is zero everywhere. P:
//   t0: v0 = (0.003, 0.004, 0)  v1 = (0, 0, 0)          v2 = (0, 0, 0.002)
//   t1: v0 = (0, 0, 0)          v1 = (0, 0.006, 0.008)  v2 = (0, 0, 0)
// e = ‖P − G‖ (m):  t0: [0.005, 0, 0.002]   t1: [0, 0.010, 0]
VertexArray hand_pred() {
  return VertexArray::from_vector({0.003f, 0.004f, 0, 0, 0, 0, 0, 0, 0.002f,  //
                                   0, 0, 0, 0, 0.006f, 0.008f, 0, 0, 0},
                                  2, 3);
}
VertexArray zeros(int64_t T, int64_t V) { return VertexArray::from_vector(std::vector<float>(static_cast<size_t>(T * V * 3), 0.0f), T, V); }
const std::vector<int32_t> kHandLips{0, 1};
const std::vector<int32_t> kHandUpper{1, 2};
// Template: v1 = (0, 0, 0.001), others 0.
const std::vector<double> kHandTemplate{0, 0, 0, 0, 0, 0.001, 0, 0, 0};

ScoreSettings hand_settings() {
  ScoreSettings s;
  s.metrics = parse_metric_list("all");
  s.lips = &kHandLips;
  s.upper_face = &kHandUpper;
  s.lip_pair = LipPair{0, 1};
  s.template_positions = kHandTemplate.data();
  return s;
}

// Random smooth-ish data on a 2^-12 m grid (|x| < 0.0625 m), so that adding 0.25 m is exact in float.
VertexArray random_grid(std::mt19937& rng, int64_t T, int64_t V) {
  std::uniform_int_distribution<int> q(-256, 256);
  std::vector<float> buf(static_cast<size_t>(T * V * 3));
  for (float& x : buf) x = static_cast<float>(q(rng)) / 4096.0f;
  return VertexArray::from_vector(std::move(buf), T, V);
}

VertexArray translated(const VertexArray& x, float dx, float dy, float dz) {
  std::vector<float> buf = x.to_vector();
  for (size_t i = 0; i < buf.size(); i += 3) {
    buf[i] += dx;
    buf[i + 1] += dy;
    buf[i + 2] += dz;
  }
  return VertexArray::from_vector(std::move(buf), x.frames, x.vertices);
}

struct RandomCase {
  VertexArray pred, gt;
  std::vector<int32_t> lips{1, 4, 5, 9, 13, 17};
  std::vector<int32_t> upper{0, 2, 3, 8, 11, 12, 19};
  std::vector<double> tmpl;  ///< on the float grid, as a float32 file's Template::positions_f64
  ScoreSettings settings() const {
    ScoreSettings s;
    s.metrics = parse_metric_list("all");
    s.lips = &lips;
    s.upper_face = &upper;
    s.lip_pair = LipPair{4, 13};
    s.template_positions = tmpl.data();
    return s;
  }
};

RandomCase random_case(unsigned seed) {
  std::mt19937 rng(seed);
  RandomCase c;
  c.pred = random_grid(rng, 7, 20);
  c.gt = random_grid(rng, 7, 20);
  const std::vector<float> t = random_grid(rng, 1, 20).to_vector();
  c.tmpl.assign(t.begin(), t.end());
  return c;
}

}  // namespace

TEST_CASE("hand case: Imitator dialect and mve", "[metrics][dialects]") {
  VertexErrors e = vertex_errors(hand_pred(), zeros(2, 3), kHandLips);
  // l2_face = (0.005 + 0.002 + 0.010) / 6 m = 2.8333 mm; mve the same in meters.
  CHECK(e.l2_face_mm == Approx(17.0 / 6.0).epsilon(1e-6));
  CHECK(e.mve_m == Approx(0.017 / 6.0).epsilon(1e-6));
  // lip_max = mean(max(0.005, 0), max(0, 0.010)) = 0.0075 m = 7.5 mm.
  CHECK(e.lip_max_mm == Approx(7.5).epsilon(1e-6));
  // l2_lip = (0.005 + 0 + 0 + 0.010) / 4 = 3.75 mm.
  CHECK(e.l2_lip_mm == Approx(3.75).epsilon(1e-6));
  // l2_lip_imitator = (5 + 10) mm / (T·V = 6) = 2.5 mm (= 3.75 · |L|/V = 3.75 · 2/3).
  CHECK(e.l2_lip_imitator_mm == Approx(2.5).epsilon(1e-6));
  // lve sums: 0.005² + 0.010² = 1.25e-4 m² over 2 frames.
  CHECK(e.lve_sum_m2 == Approx(1.25e-4).epsilon(1e-6));
  CHECK(l2_face_mm(hand_pred(), zeros(2, 3)) == e.l2_face_mm);
  CHECK(mve_m(hand_pred(), zeros(2, 3)) == e.mve_m);
  CHECK(lip_max_mm(hand_pred(), zeros(2, 3), kHandLips) == e.lip_max_mm);
  CHECK(l2_lip_mm(hand_pred(), zeros(2, 3), kHandLips) == e.l2_lip_mm);
  CHECK(l2_lip_imitator_mm(hand_pred(), zeros(2, 3), kHandLips) == e.l2_lip_imitator_mm);
}

TEST_CASE("hand case: CodeTalker and MeshTalk lip vertex errors", "[metrics][dialects]") {
  // lve_codetalker: per-frame max of squared distance: 0.005² = 2.5e-5, 0.010² = 1e-4 -> mean 6.25e-5 m².
  LveSums s = lve_codetalker(hand_pred(), zeros(2, 3), kHandLips);
  CHECK(s.frames == 2);
  CHECK(s.sum_m2 == Approx(1.25e-4).epsilon(1e-6));
  CHECK(s.mean() == Approx(6.25e-5).epsilon(1e-6));
  // lve_meshtalk: t0 lip P = (0.003,0.004,0),(0,0,0), mean (0.0015,0.002,0) -> centred norms 0.0025;
  // t1 lip P = (0,0,0),(0,0.006,0.008), mean (0,0.003,0.004) -> centred norms 0.005. G centred = 0.
  // mean(0.0025, 0.005) = 0.00375 m.
  CHECK(lve_meshtalk_m(hand_pred(), zeros(2, 3), kHandLips) == Approx(0.00375).epsilon(1e-6));
  // Pooled over sequences: (1.25e-4 + 3·1e-4) / (2 + 3) = 8.5e-5, not the mean of means (8.125e-5).
  CHECK(lve_codetalker_pooled({s, LveSums{3e-4, 3}}) == Approx(8.5e-5).epsilon(1e-6));
  CHECK_THROWS_AS(lve_codetalker_pooled({}), InputError);
}

TEST_CASE("hand case: FDD against the template", "[metrics][dialects]") {
  // m_tv = ‖x_tv − template_v‖², U = {1, 2}, template v1 = (0,0,0.001), v2 = 0.
  // P v1: t0 ‖(0,0,−0.001)‖² = 1e-6, t1 ‖(0,0.006,0.007)‖² = 8.5e-5 -> std (ddof 0) = 4.2e-5
  // P v2: t0 4e-6, t1 0 -> std 2e-6.   mean_v σ(P) = 2.2e-5.
  // G v1: 1e-6 both frames, v2: 0 -> σ = 0.   fdd = 0 − 2.2e-5 = −2.2e-5 m² (signed).
  FddResult f = fdd(hand_pred(), zeros(2, 3), kHandTemplate.data(), kHandUpper);
  CHECK(f.pred_motion_std_m2 == Approx(2.2e-5).epsilon(1e-5));
  CHECK(f.gt_motion_std_m2 == Approx(0.0).margin(1e-15));
  CHECK(f.fdd_codetalker_m2 == Approx(-2.2e-5).epsilon(1e-5));
  CHECK(f.fdd_abs_m2 == Approx(2.2e-5).epsilon(1e-5));
  // Swapping P and G flips the sign.
  FddResult g = fdd(zeros(2, 3), hand_pred(), kHandTemplate.data(), kHandUpper);
  CHECK(g.fdd_codetalker_m2 == Approx(2.2e-5).epsilon(1e-5));
  CHECK(g.fdd_abs_m2 == f.fdd_abs_m2);
}

TEST_CASE("hand case: velocity error and Lip-Sync", "[metrics][dialects]") {
  // D = P − G = P. D1 − D0: v0 (−0.003,−0.004,0) -> 0.005; v1 (0,0.006,0.008) -> 0.010;
  // v2 (0,0,−0.002) -> 0.002. Σ = 0.017 m over (T−1)·V = 3 -> 5.6667 mm/frame.
  CHECK(velocity_error_mm(hand_pred(), zeros(2, 3)) == Approx(17.0 / 3.0).epsilon(1e-6));
  // Lip pair (0,1): d_G = [0, 0]; d_P = [5, 10] mm. DTW: D11 = 5, D12 = 15, D21 = 10,
  // D22 = 10 + min(5, 15, 10) = 15 -> / T_G = 2 -> 7.5 mm.
  CHECK(lip_sync_mm(hand_pred(), zeros(2, 3), LipPair{0, 1}) == Approx(7.5).epsilon(1e-6));
  CHECK(lip_sync_curves_mm(std::vector<double>{0, 0}, std::vector<double>{5, 10}) == 7.5);
  // Divided by the ground-truth length: d_G = [0,0,0] vs d_P = [3]: DTW = 9, / 3 = 3.
  CHECK(lip_sync_curves_mm(std::vector<double>{0, 0, 0}, std::vector<double>{3}) == 3.0);
  CHECK(lip_sync_curves_mm(std::vector<double>{3}, std::vector<double>{0, 0, 0}) == 9.0);
  CHECK_THROWS_AS(lip_sync_curves_mm(std::vector<double>{}, std::vector<double>{1}), InputError);
  CHECK_THROWS_AS(velocity_error_mm(hand_pred().first(1), zeros(1, 3)), InputError);
}

TEST_CASE("hand case: per-vertex error", "[metrics][dialects]") {
  // v0: mean(5, 0) = 2.5 mm, v1: mean(0, 10) = 5 mm, v2: mean(2, 0) = 1 mm.
  auto e = mean_vertex_error_mm(hand_pred(), zeros(2, 3));
  REQUIRE(e.size() == 3);
  CHECK(e[0] == Approx(2.5).epsilon(1e-6));
  CHECK(e[1] == Approx(5.0).epsilon(1e-6));
  CHECK(e[2] == Approx(1.0).epsilon(1e-6));
}

TEST_CASE("hand case: the one-pass scorer", "[metrics][dialects][evaluate]") {
  ScoreSettings s = hand_settings();
  s.keep_curves = true;
  SequenceScore r = score_sequence(hand_pred(), zeros(2, 3), s);
  REQUIRE(r.values.size() == 12);
  CHECK(r.values.at("l2_face") == Approx(17.0 / 6.0).epsilon(1e-6));
  CHECK(r.values.at("mve") == Approx(0.017 / 6.0).epsilon(1e-6));
  // mve_pooled: per frame mean_v e = (0.005 + 0.002) / 3 and 0.010 / 3 -> Σ_t = 0.017 / 3 over 2 frames.
  CHECK(r.values.at("mve_pooled") == Approx(0.017 / 6.0).epsilon(1e-6));
  CHECK(r.pooled.at("mve_pooled").first == Approx(0.017 / 3.0).epsilon(1e-6));
  CHECK(r.pooled.at("mve_pooled").second == 2);
  CHECK(r.values.at("lip_max") == Approx(7.5).epsilon(1e-6));
  CHECK(r.values.at("l2_lip") == Approx(3.75).epsilon(1e-6));
  CHECK(r.values.at("l2_lip_imitator") == Approx(2.5).epsilon(1e-6));
  CHECK(r.values.at("lve_codetalker") == Approx(6.25e-5).epsilon(1e-6));
  CHECK(r.values.at("lve_meshtalk") == Approx(0.00375).epsilon(1e-6));
  CHECK(r.values.at("fdd_codetalker") == Approx(-2.2e-5).epsilon(1e-5));
  CHECK(r.values.at("fdd_abs") == Approx(2.2e-5).epsilon(1e-5));
  CHECK(r.values.at("velocity_error") == Approx(17.0 / 3.0).epsilon(1e-6));
  CHECK(r.values.at("lip_sync") == Approx(7.5).epsilon(1e-6));
  CHECK(r.pooled.at("lve_codetalker").first == Approx(1.25e-4).epsilon(1e-6));
  CHECK(r.pooled.at("lve_codetalker").second == 2);
  CHECK(r.pooled.size() == 2);  // only the pooled dialects
  REQUIRE(r.lip_distance_gt.size() == 2);
  CHECK(r.lip_distance_gt[0] == 0.0);
  CHECK(r.lip_distance_pred[0] == Approx(5.0).epsilon(1e-6));
  CHECK(r.lip_distance_pred[1] == Approx(10.0).epsilon(1e-6));
  REQUIRE(r.lip_max_per_frame.size() == 2);
  CHECK(r.lip_max_per_frame[0] == Approx(5.0).epsilon(1e-6));
  CHECK(r.lip_max_per_frame[1] == Approx(10.0).epsilon(1e-6));
  // Curves are not kept by default.
  SequenceScore q = score_sequence(hand_pred(), zeros(2, 3), hand_settings());
  CHECK(q.lip_distance_gt.empty());
  CHECK(q.lip_max_per_frame.empty());
  CHECK(q.values == r.values);
}

TEST_CASE("landmarks take precedence over the lip pair", "[metrics][dialects][evaluate]") {
  ScoreSettings s = hand_settings();
  s.metrics = {"lip_sync"};
  s.lip_pair = LipPair{0, 2};
  // Landmarks equal to vertices 0 and 1 (b = (1,0,0)) -> the hand case's 7.5 mm.
  s.lip_landmarks = std::pair{Landmark{{0, 2, 1}, {1, 0, 0}}, Landmark{{1, 2, 0}, {1, 0, 0}}};
  CHECK(score_sequence(hand_pred(), zeros(2, 3), s).values.at("lip_sync") == Approx(7.5).epsilon(1e-6));
  s.lip_landmarks.reset();  // pair (0,2): d_P = [‖v0−v2‖ = sqrt(29)·1e-3 m, 0] ≈ [5.385, 0]
  const double d0 = std::sqrt(0.003 * 0.003 + 0.004 * 0.004 + 0.002 * 0.002) * 1000.0;
  // DTW([0,0], [d0, 0]): D11 = d0, D12 = d0, D21 = 2·d0, D22 = 0 + min(d0, d0, 2·d0) = d0 -> / 2.
  CHECK(score_sequence(hand_pred(), zeros(2, 3), s).values.at("lip_sync") == Approx(d0 / 2).epsilon(1e-6));
}

TEST_CASE("identical inputs give 0 for every metric", "[metrics][dialects][properties]") {
  RandomCase c = random_case(7);
  SequenceScore r = score_sequence(c.gt, c.gt, c.settings());
  REQUIRE(r.values.size() == 12);
  for (const auto& [name, v] : r.values) {
    INFO(name);
    CHECK(v == 0.0);
  }
  for (double e : mean_vertex_error_mm(c.gt, c.gt)) CHECK(e == 0.0);
}

TEST_CASE("rigid translation of P and G changes nothing but FDD", "[metrics][dialects][properties]") {
  RandomCase c = random_case(11);
  SequenceScore a = score_sequence(c.pred, c.gt, c.settings());
  RandomCase moved = c;
  moved.pred = translated(c.pred, 0.25f, -0.5f, 0.125f);  // exact in float on the 2^-12 grid
  moved.gt = translated(c.gt, 0.25f, -0.5f, 0.125f);
  SequenceScore b = score_sequence(moved.pred, moved.gt, moved.settings());
  for (const auto& [name, v] : a.values) {
    INFO(name << ": " << v << " vs " << b.values.at(name));
    if (name.rfind("fdd", 0) == 0)
      CHECK(std::abs(b.values.at(name) - v) > 1e-6 * std::abs(v));  // template-based: must change
    else
      CHECK(b.values.at(name) == Approx(v).epsilon(1e-12));
  }
}

TEST_CASE("l2_lip_imitator is l2_lip scaled by |L|/V", "[metrics][dialects][properties]") {
  for (unsigned seed : {1u, 2u, 3u}) {
    RandomCase c = random_case(seed);
    VertexErrors e = vertex_errors(c.pred, c.gt, c.lips);
    CHECK(e.l2_lip_imitator_mm == Approx(e.l2_lip_mm * 6.0 / 20.0).epsilon(1e-12));
    CHECK(e.l2_lip_mm > 0.0);
    // And the mean of the per-vertex errors is l2_face.
    double s = 0;
    for (double v : mean_vertex_error_mm(c.pred, c.gt)) s += v;
    CHECK(s / 20.0 == Approx(e.l2_face_mm).epsilon(1e-12));
  }
}

TEST_CASE("swapping P and G: symmetric metrics stay, FDD flips sign", "[metrics][dialects][properties]") {
  RandomCase c = random_case(5);
  SequenceScore a = score_sequence(c.pred, c.gt, c.settings());
  SequenceScore b = score_sequence(c.gt, c.pred, c.settings());
  for (const auto& [name, v] : a.values) {
    INFO(name);
    if (name == "fdd_codetalker")
      CHECK(b.values.at(name) == Approx(-v).epsilon(1e-12));
    else
      CHECK(b.values.at(name) == Approx(v).epsilon(1e-12));  // lip_sync: DTW symmetric, T_G = T_P
  }
  CHECK(a.values.at("fdd_abs") == std::abs(a.values.at("fdd_codetalker")));
}

TEST_CASE("the one-pass scorer equals the standalone functions", "[metrics][dialects][evaluate]") {
  for (unsigned seed : {21u, 22u}) {
    RandomCase c = random_case(seed);
    SequenceScore r = score_sequence(c.pred, c.gt, c.settings());
    VertexErrors e = vertex_errors(c.pred, c.gt, c.lips);
    FddResult f = fdd(c.pred, c.gt, c.tmpl.data(), c.upper);
    CHECK(r.values.at("l2_face") == Approx(e.l2_face_mm).epsilon(1e-14));
    CHECK(r.values.at("mve") == Approx(e.mve_m).epsilon(1e-14));
    CHECK(r.values.at("lip_max") == Approx(e.lip_max_mm).epsilon(1e-14));
    CHECK(r.values.at("l2_lip") == Approx(e.l2_lip_mm).epsilon(1e-14));
    CHECK(r.values.at("l2_lip_imitator") == Approx(e.l2_lip_imitator_mm).epsilon(1e-14));
    CHECK(r.values.at("lve_codetalker") == Approx(lve_codetalker(c.pred, c.gt, c.lips).mean()).epsilon(1e-14));
    CHECK(r.values.at("lve_meshtalk") == Approx(lve_meshtalk_m(c.pred, c.gt, c.lips)).epsilon(1e-14));
    CHECK(r.values.at("fdd_codetalker") == Approx(f.fdd_codetalker_m2).epsilon(1e-14));
    CHECK(r.values.at("fdd_abs") == Approx(f.fdd_abs_m2).epsilon(1e-14));
    CHECK(r.values.at("velocity_error") == Approx(velocity_error_mm(c.pred, c.gt)).epsilon(1e-14));
    CHECK(r.values.at("lip_sync") == Approx(lip_sync_mm(c.pred, c.gt, LipPair{4, 13})).epsilon(1e-14));
    // A subset gives the same values as the full set.
    ScoreSettings only = c.settings();
    only.metrics = {"lip_max", "lve_codetalker"};
    SequenceScore o = score_sequence(c.pred, c.gt, only);
    CHECK(o.values.size() == 2);
    CHECK(o.values.at("lip_max") == Approx(r.values.at("lip_max")).epsilon(1e-14));
    CHECK(o.pooled.at("lve_codetalker").first == Approx(r.pooled.at("lve_codetalker").first).epsilon(1e-14));
    // Deterministic.
    CHECK(score_sequence(c.pred, c.gt, c.settings()).values == r.values);
  }
}

TEST_CASE("strided views score like contiguous copies", "[metrics][dialects][evaluate]") {
  std::mt19937 rng(3);
  VertexArray gt60 = random_grid(rng, 14, 20), pred = random_grid(rng, 7, 20);
  VertexArray strided = gt60.every(2);
  VertexArray copy = VertexArray::from_vector(strided.to_vector(), 7, 20);
  RandomCase c = random_case(1);
  CHECK(score_sequence(pred, strided, c.settings()).values == score_sequence(pred, copy, c.settings()).values);
}

TEST_CASE("metric table, names and list parsing", "[metrics][evaluate]") {
  const auto& t = metric_table();
  REQUIRE(t.size() == 16);
  std::vector<std::string> names, all_names;
  for (const auto& m : t) {
    names.push_back(m.name);
    if (m.in_all) all_names.push_back(m.name);
  }
  CHECK(names == std::vector<std::string>{"lip_sync", "lip_max", "l2_lip", "l2_lip_imitator", "l2_face", "lve_codetalker",
                                          "lve_meshtalk", "fdd_codetalker", "fdd_abs", "mve", "mve_pooled",
                                          "velocity_error", "lve_3diface", "dtw_face_3diface", "lip_distance_bias", "mtm"});
  // "all" is the twelve dialects of the result-JSON contract; the later ones only when named.
  CHECK(all_names == std::vector<std::string>(names.begin(), names.begin() + 12));
  CHECK(metric_info("lip_max").unit == "mm");
  CHECK(metric_info("lip_max").dialect == "imitator");
  CHECK(metric_info("lve_codetalker").unit == "m^2");
  CHECK(metric_info("lve_codetalker").aggregation == Aggregation::kPooledFrames);
  CHECK(std::string(to_string(metric_info("lve_codetalker").aggregation)) == "pooled_frames");
  CHECK(metric_info("lve_meshtalk").unit == "m");
  CHECK(metric_info("fdd_codetalker").unit == "m^2");
  CHECK(metric_info("fdd_codetalker").better == Better::kCloserToZero);
  CHECK(std::string(to_string(Better::kCloserToZero)) == "closer_to_zero");
  CHECK(metric_info("fdd_abs").region == RegionKind::kUpperFace);
  CHECK(std::string(to_string(RegionKind::kUpperFace)) == "upper_face");
  CHECK(metric_info("mve").region == RegionKind::kAllVertices);
  CHECK(std::string(to_string(RegionKind::kAllVertices)) == "all_vertices");
  CHECK(metric_info("lip_sync").region == RegionKind::kLipPair);
  CHECK(std::string(to_string(RegionKind::kLipPair)) == "lip_pair");
  CHECK(std::string(to_string(RegionKind::kLips)) == "lips");
  CHECK(metric_info("velocity_error").unit == "mm/frame");
  for (const auto& m : t) {
    INFO(m.name);
    CHECK(!m.description.empty());
    CHECK(m.accumulators != 0u);  // every dialect reads something the scorer accumulates
    CHECK(m.finish != nullptr);
    CHECK(m.min_frames >= 1);
  }
  try {
    metric_info("lip_vertex_error");
    FAIL("expected InputError");
  } catch (const InputError& e) {
    CHECK(e.file() == "metrics");
    CHECK_THAT(e.what(), Catch::Contains("unknown metric 'lip_vertex_error'") && Catch::Contains("lip_sync, lip_max"));
  }
  CHECK(parse_metric_list("all") == all_names);
  CHECK(parse_metric_list(" lip_max, l2_face ,lip_max") == std::vector<std::string>{"lip_max", "l2_face"});
  CHECK_THROWS_AS(parse_metric_list(""), InputError);
  CHECK_THROWS_WITH(parse_metric_list("lip_max,,l2_face"), Catch::Contains("empty name"));
  CHECK_THROWS_WITH(parse_metric_list("lip_max,nope"), Catch::Contains("unknown metric 'nope'"));
  CHECK_THROWS_AS(parse_metric_list("all,lip_max"), InputError);
}

TEST_CASE("aggregation: mve_pooled weighs every frame, mve every sequence", "[metrics][evaluate]") {
  // Sequence A: 1 frame, every vertex off by 4 mm; sequence B: 3 frames, exact (V = 3 both).
  const VertexArray a_gt = zeros(1, 3), b_gt = zeros(3, 3);
  std::vector<float> off(9, 0.0f);
  for (size_t v = 0; v < 3; ++v) off[3 * v + 2] = 0.004f;
  const VertexArray a_pred = VertexArray::from_vector(off, 1, 3);
  ScoreSettings s;
  s.metrics = {"mve", "mve_pooled"};
  const std::vector<SequenceScore> q{score_sequence(a_pred, a_gt, s), score_sequence(b_gt, b_gt, s)};
  const auto agg = aggregate(q, s.metrics);
  // mve: (0.004 + 0) / 2 sequences = 0.002 m. FaceDiffuser: 0.004 m over 1 of 4 frames = 0.001 m.
  CHECK(agg.at("mve") == Approx(0.002).epsilon(1e-6));
  CHECK(agg.at("mve_pooled") == Approx(0.001).epsilon(1e-6));
  CHECK(q[0].values.at("mve_pooled") == q[0].values.at("mve"));  // per sequence the two agree
  CHECK(q[1].pooled.at("mve_pooled") == std::pair<double, int64_t>{0.0, 3});
}

TEST_CASE("aggregation: mean over sequences, lve_codetalker pooled over frames", "[metrics][evaluate]") {
  SequenceScore a, b;
  a.values = {{"lip_max", 2.0}, {"lve_codetalker", 2.0}, {"fdd_codetalker", -1.0}};
  a.pooled["lve_codetalker"] = {2.0, 1};
  b.values = {{"lip_max", 4.0}, {"lve_codetalker", 0.0}, {"fdd_codetalker", 3.0}};
  b.pooled["lve_codetalker"] = {0.0, 3};
  auto m = aggregate({a, b}, {"lip_max", "lve_codetalker", "fdd_codetalker"});
  CHECK(m.at("lip_max") == 3.0);
  CHECK(m.at("lve_codetalker") == 0.5);  // (2 + 0) / (1 + 3), not (2 + 0) / 2
  CHECK(m.at("fdd_codetalker") == 1.0);  // signed values cancel
  CHECK(m.size() == 3);
  CHECK_THROWS_WITH(aggregate({}, {"lip_max"}), Catch::Contains("sequences: none to aggregate"));
  CHECK_THROWS_WITH(aggregate({a, b}, {"l2_face"}), Catch::Contains("sequence 0 has no value for metric l2_face"));
  CHECK_THROWS_AS(aggregate({a}, {"bogus"}), InputError);
}

TEST_CASE("the scorer rejects missing or invalid inputs", "[metrics][evaluate]") {
  ScoreSettings s = hand_settings();
  SECTION("shape mismatch and empty sequences") {
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(3, 3), s), Catch::Contains("prediction: has 2 frames"));
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 4), s), Catch::Contains("4 vertices"));
    CHECK_THROWS_WITH(score_sequence(zeros(0, 3), zeros(0, 3), s), Catch::Contains("no frames"));
  }
  SECTION("missing region, template or lip pair") {
    s.lips = nullptr;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("needs the lip region"));
    s = hand_settings();
    s.upper_face = nullptr;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("needs the upper-face region"));
    s = hand_settings();
    s.template_positions = nullptr;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("template"));
    s = hand_settings();
    s.lip_pair.reset();
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("needs a lip pair"));
    // Metrics that need none of them work without.
    ScoreSettings bare;
    bare.metrics = {"l2_face", "mve", "velocity_error"};
    CHECK(score_sequence(hand_pred(), zeros(2, 3), bare).values.at("l2_face") == Approx(17.0 / 6.0).epsilon(1e-6));
  }
  SECTION("invalid indices") {
    std::vector<int32_t> unsorted{1, 0}, outside{0, 3}, dup{1, 1};
    s.lips = &unsorted;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("sorted and unique"));
    s.lips = &dup;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("sorted and unique"));
    s.lips = &outside;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("lip region: index 3 is outside [0, 3)"));
    s = hand_settings();
    s.upper_face = &outside;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("upper-face region: index 3"));
    s = hand_settings();
    s.lip_pair = LipPair{0, 5};
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("lip_pair: vertex 5"));
    std::vector<int32_t> empty;
    s = hand_settings();
    s.lips = &empty;
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("lip region: is empty"));
  }
  SECTION("inputs that no requested metric uses are not checked") {
    std::vector<int32_t> outside{0, 7};
    s.metrics = {"l2_face", "mve"};
    s.lips = &outside;
    s.upper_face = &outside;
    s.lip_pair = LipPair{0, 99};
    CHECK(score_sequence(hand_pred(), zeros(2, 3), s).values.size() == 2);
    s.keep_curves = true;  // curves use the lips and the pair: now they must fit
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("lip region: index 7"));
  }
  SECTION("unknown metric, none requested, one frame for velocity") {
    s.metrics = {"lip_max", "nope"};
    CHECK_THROWS_WITH(score_sequence(hand_pred(), zeros(2, 3), s), Catch::Contains("unknown metric 'nope'"));
    s.metrics.clear();
    CHECK_THROWS_AS(score_sequence(hand_pred(), zeros(2, 3), s), InputError);
    s.metrics = {"velocity_error"};
    CHECK_THROWS_WITH(score_sequence(hand_pred().first(1), zeros(1, 3), s), Catch::Contains("at least 2 frames"));
  }
  SECTION("standalone functions check too") {
    CHECK_THROWS_AS(vertex_errors(hand_pred(), zeros(3, 3), kHandLips), InputError);
    CHECK_THROWS_AS(lve_meshtalk_m(hand_pred(), zeros(2, 3), {2, 1}), InputError);
    CHECK_THROWS_AS(fdd(hand_pred(), zeros(2, 3), nullptr, kHandUpper), InputError);
    CHECK_THROWS_AS(lip_sync_mm(hand_pred(), zeros(2, 3), LipPair{0, 9}), InputError);
    CHECK_THROWS_AS(mean_vertex_error_mm(hand_pred(), zeros(2, 2)), InputError);
  }
}

TEST_CASE("fused distance kernel: the scalar formula bit for bit, any V", "[metrics][evaluate][kernels]") {
  std::mt19937 rng(17);
  std::normal_distribution<float> n(0.0f, 0.05f);
  for (int64_t V : {1, 3, 4, 5, 7, 8, 23, 5023}) {
    std::vector<float> p(static_cast<size_t>(3 * V)), g(p.size());
    for (size_t i = 0; i < p.size(); ++i) {
      p[i] = n(rng);
      g[i] = n(rng);
    }
    // The documented arithmetic, written out: squares in double, 4 partial sums, then the tail.
    std::vector<double> want(static_cast<size_t>(V));
    double s[4] = {0, 0, 0, 0};
    for (int64_t v = 0; v < V; ++v) {
      const auto i = static_cast<size_t>(3 * v);
      const double dx = double(p[i]) - double(g[i]), dy = double(p[i + 1]) - double(g[i + 1]),
                   dz = double(p[i + 2]) - double(g[i + 2]);
      want[static_cast<size_t>(v)] = dx * dx + dy * dy + dz * dz;
    }
    const int64_t body = V / 4 * 4;
    for (int64_t v = 0; v < body; ++v) s[v % 4] += std::sqrt(want[static_cast<size_t>(v)]);
    double total = (s[0] + s[1]) + (s[2] + s[3]);
    for (int64_t v = body; v < V; ++v) total += std::sqrt(want[static_cast<size_t>(v)]);
    std::vector<double> sq(static_cast<size_t>(V), -1.0);
    INFO("V = " << V);
    CHECK(squared_distances_sum_sqrt(p.data(), g.data(), V, sq.data()) == total);
    CHECK(sq == want);
    p[static_cast<size_t>(3 * V - 1)] = std::numeric_limits<float>::infinity();  // the last float
    CHECK_FALSE(std::isfinite(squared_distances_sum_sqrt(p.data(), g.data(), V, sq.data())));
  }
}

TEST_CASE("compute_frames over any split equals add_frame", "[metrics][evaluate]") {
  std::mt19937 rng(29);
  RandomCase c;
  c.pred = random_grid(rng, 23, 20);
  c.gt = random_grid(rng, 23, 20);
  const std::vector<float> t = random_grid(rng, 1, 20).to_vector();
  c.tmpl.assign(t.begin(), t.end());
  ScoreSettings s = c.settings();
  s.keep_curves = true;
  const SequenceScore want = score_sequence(c.pred, c.gt, s);
  REQUIRE(want.values.size() == 12);
  const SequenceScorer::Frames f{c.pred.data, c.pred.frame_stride, c.gt.data, c.gt.frame_stride};
  for (const std::vector<int64_t>& cuts : std::vector<std::vector<int64_t>>{{0, 23}, {0, 1, 23}, {0, 11, 12, 23}, {0, 5, 9, 17, 22, 23}}) {
    SequenceScorer sc(23, 20, s);
    sc.begin_frames();
    for (size_t k = cuts.size() - 1; k-- > 0;)  // ranges in reverse: the order of computing does not matter
      CHECK(sc.compute_frames(f, cuts[k], cuts[k + 1]).empty());  // all-vertex metrics: every frame checked
    sc.commit_frames(f);
    const SequenceScore got = sc.finish();
    CHECK(got.values == want.values);
    CHECK(got.pooled == want.pooled);
    CHECK(got.lip_distance_gt == want.lip_distance_gt);
    CHECK(got.lip_max_per_frame == want.lip_max_per_frame);
  }
  // Without an all-vertex metric nothing is known about the frames: all are returned unchecked.
  ScoreSettings lips_only = c.settings();
  lips_only.metrics = {"lip_max"};
  SequenceScorer sc(23, 20, lips_only);
  sc.begin_frames();
  CHECK(sc.compute_frames(f, 0, 23).size() == 23);
  CHECK_THROWS_AS(SequenceScorer(23, 20, lips_only).commit_frames(f), std::logic_error);
}

}  // namespace LIPBENCH_UNITY_ID
