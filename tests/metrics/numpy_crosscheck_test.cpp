// Cross-check against tools/metrics_reference.py, an independent numpy implementation of
// METRICS.md: it generates a random dataset (raw float32 .bin files, gt at 60 fps, predictions at
// 30 fps, region lists with duplicates), and its expected metrics; we align, score and aggregate.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "core/dataset_model.hpp"
#include "metrics/alignment.hpp"
#include "metrics/dtw.hpp"
#include "metrics/sequence_scorer.hpp"
#include "metrics/fdd.hpp"
#include "metrics/lip_distance.hpp"
#include "metrics/lip_sync.hpp"
#include "metrics/lve.hpp"
#include "metrics/per_vertex_error.hpp"
#include "metrics/velocity.hpp"
#include "metrics/vertex_error.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using lipbench::LipPair;
using lipbench::Region;
using lipbench::VertexArray;
using nlohmann::json;
using namespace lipbench::metrics;

namespace {

std::vector<float> read_floats(const std::string& path, size_t count) {
  std::vector<float> buf(count);
  FILE* f = std::fopen(path.c_str(), "rb");
  REQUIRE(f != nullptr);
  const size_t got = std::fread(buf.data(), sizeof(float), count, f);
  char extra;
  const size_t more = std::fread(&extra, 1, 1, f);
  std::fclose(f);
  REQUIRE(got == count);
  REQUIRE(more == 0);  // the file holds exactly the announced shape
  return buf;
}

json read_json(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  REQUIRE(f != nullptr);
  std::string s;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
  std::fclose(f);
  return json::parse(s);
}

bool close(double got, double want, double rel = 1e-9) {
  return std::abs(got - want) <= rel * std::max(std::abs(got), std::abs(want)) + 1e-15;
}

#define CHECK_CLOSE(got, want)                                        \
  do {                                                                \
    const double g_ = (got), w_ = (want);                             \
    INFO(#got << " = " << g_ << ", numpy: " << w_);                   \
    CHECK(close(g_, w_));                                             \
  } while (0)

}  // namespace

TEST_CASE("metrics agree with the independent numpy reference", "[metrics][numpy]") {
  lipbench::test::ScratchDir dir("metrics-numpy");
  auto r = lipbench::test::run(std::string(LIPBENCH_PYTHON) + " " + LIPBENCH_SOURCE_DIR +
                               "/tools/metrics_reference.py --generate " + dir.path.string() + " --seed 1");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const json meta = read_json(dir / "meta.json");
  const json expected = read_json(dir / "expected.json");

  const int64_t V = meta.at("vertices").get<int64_t>();
  const double pred_fps = meta.at("pred_fps").get<double>(), gt_fps = meta.at("gt_fps").get<double>();
  // C++ callers pass sorted unique sets: de-duplicate the raw lists as the region loaders do.
  Region lips = Region::from_indices("lips", meta.at("lips_raw").get<std::vector<int64_t>>(), "meta.json");
  std::vector<int64_t> upper_raw = meta.at("upper_face_raw").at("forehead").get<std::vector<int64_t>>();
  for (int64_t v : meta.at("upper_face_raw").at("eye_region").get<std::vector<int64_t>>()) upper_raw.push_back(v);
  Region upper = Region::from_indices("upper_face", upper_raw, "meta.json");
  CHECK(lips.deduplicated());
  CHECK(upper.deduplicated());
  CHECK(lips.indices == expected.at("lips_unique").get<std::vector<int32_t>>());
  CHECK(upper.indices == expected.at("upper_face_unique").get<std::vector<int32_t>>());
  const auto pair_v = meta.at("lip_pair").get<std::vector<int32_t>>();
  const LipPair pair{pair_v.at(0), pair_v.at(1)};
  const std::vector<float> tmpl_f32 = read_floats(dir / "template.bin", static_cast<size_t>(V * 3));
  const std::vector<double> tmpl(tmpl_f32.begin(), tmpl_f32.end());  // a float32 file, widened

  const auto faces = meta.at("faces").get<std::vector<std::array<int32_t, 3>>>();
  std::vector<double> b_coords;
  for (const auto& row : meta.at("lmk_b_coords"))
    for (double b : row) b_coords.push_back(b);
  const auto landmarks = landmarks_from_embedding(faces, meta.at("lmk_face_idx").get<std::vector<int64_t>>(), b_coords);
  REQUIRE(landmarks.size() == 51);
  const auto lip_landmarks = imitator_lip_landmarks(landmarks);

  ScoreSettings s;
  s.metrics = parse_metric_list("all");
  s.lips = &lips.indices;
  s.upper_face = &upper.indices;
  s.lip_pair = pair;
  s.template_positions = tmpl.data();
  s.keep_curves = true;
  ScoreSettings s_lmk = s;
  s_lmk.metrics = {"lip_sync"};
  s_lmk.lip_landmarks = lip_landmarks;

  std::vector<SequenceScore> scores, scores_lmk;
  const json& seqs = meta.at("sequences");
  REQUIRE(seqs.size() == expected.at("sequences").size());
  int dropped_total = 0;
  for (size_t i = 0; i < seqs.size(); ++i) {
    const json& m = seqs[i];
    const json& want = expected.at("sequences")[i];
    INFO("sequence " << m.at("id").get<std::string>());
    const int64_t Tp = m.at("pred_frames").get<int64_t>(), Tg = m.at("gt_frames").get<int64_t>();
    VertexArray pred = VertexArray::from_vector(read_floats(dir / m.at("pred_file").get<std::string>(), static_cast<size_t>(Tp * V * 3)), Tp, V);
    VertexArray gt = VertexArray::from_vector(read_floats(dir / m.at("gt_file").get<std::string>(), static_cast<size_t>(Tg * V * 3)), Tg, V);
    AlignedPair a = align_frames(pred, pred_fps, gt, gt_fps);
    CHECK(a.gt_stride == 2);
    CHECK(a.pred.frames == want.at("frames").get<int64_t>());
    CHECK(a.frames_dropped == want.at("frames_dropped").get<int64_t>());
    dropped_total += static_cast<int>(a.frames_dropped);

    SequenceScore sc = score_sequence(a.pred, a.gt, s);
    REQUIRE(want.at("metrics").size() == s.metrics.size());
    for (const auto& [name, value] : want.at("metrics").items()) {
      INFO(name);
      REQUIRE(sc.values.count(name) == 1);
      CHECK_CLOSE(sc.values.at(name), value.get<double>());
    }
    CHECK(sc.values.size() == want.at("metrics").size());
    CHECK_CLOSE(sc.pooled.at("lve_codetalker").first, want.at("lve_sum").get<double>());
    CHECK(sc.pooled.at("lve_codetalker").second == a.pred.frames);
    // Curves.
    const auto dG = want.at("lip_distance_gt").get<std::vector<double>>();
    const auto dP = want.at("lip_distance_pred").get<std::vector<double>>();
    REQUIRE(sc.lip_distance_gt.size() == dG.size());
    REQUIRE(sc.lip_distance_pred.size() == dP.size());
    for (size_t t = 0; t < dG.size(); ++t) {
      CHECK_CLOSE(sc.lip_distance_gt[t], dG[t]);
      CHECK_CLOSE(sc.lip_distance_pred[t], dP[t]);
    }
    // Standalone functions.
    VertexErrors e = vertex_errors(a.pred, a.gt, lips.indices);
    CHECK_CLOSE(e.lip_max_mm, want.at("metrics").at("lip_max").get<double>());
    CHECK_CLOSE(e.l2_lip_imitator_mm, want.at("metrics").at("l2_lip_imitator").get<double>());
    CHECK_CLOSE(lve_meshtalk_m(a.pred, a.gt, lips.indices), want.at("metrics").at("lve_meshtalk").get<double>());
    CHECK_CLOSE(fdd(a.pred, a.gt, tmpl.data(), upper.indices).fdd_codetalker_m2, want.at("metrics").at("fdd_codetalker").get<double>());
    CHECK_CLOSE(velocity_error_mm(a.pred, a.gt), want.at("metrics").at("velocity_error").get<double>());
    CHECK_CLOSE(lip_sync_mm(a.pred, a.gt, pair), want.at("metrics").at("lip_sync").get<double>());
    const auto pve = mean_vertex_error_mm(a.pred, a.gt);
    const auto pve_want = want.at("per_vertex_error_mm").get<std::vector<double>>();
    REQUIRE(pve.size() == pve_want.size());
    for (size_t v = 0; v < pve.size(); ++v) CHECK_CLOSE(pve[v], pve_want[v]);
    // Barycentric landmarks 45/49.
    SequenceScore sl = score_sequence(a.pred, a.gt, s_lmk);
    CHECK_CLOSE(sl.values.at("lip_sync"), want.at("lip_sync_landmarks").get<double>());
    CHECK_CLOSE(lip_sync_mm(a.pred, a.gt, lip_landmarks.first, lip_landmarks.second), want.at("lip_sync_landmarks").get<double>());
    // The DTW path with the package's tie-breaking.
    if (want.contains("dtw_path")) {
      auto path = dtw_path(sc.lip_distance_gt.data(), sc.lip_distance_gt.size(), sc.lip_distance_pred.data(),
                           sc.lip_distance_pred.size());
      const auto want_path = want.at("dtw_path").get<std::vector<std::pair<int64_t, int64_t>>>();
      CHECK(path.path == want_path);
    }
    scores.push_back(std::move(sc));
    scores_lmk.push_back(std::move(sl));
  }
  CHECK(dropped_total > 0);  // the generator exercises truncation on both sides

  const auto agg = aggregate(scores, s.metrics);
  REQUIRE(expected.at("aggregate").size() == s.metrics.size());
  for (const auto& [name, value] : expected.at("aggregate").items()) {
    INFO("aggregate " << name);
    CHECK_CLOSE(agg.at(name), value.get<double>());
  }
  CHECK(agg.size() == 12);
  CHECK_CLOSE(aggregate(scores_lmk, {"lip_sync"}).at("lip_sync"), expected.at("lip_sync_landmarks_mean").get<double>());
  // Pooling differs from the mean of the per-sequence values here (sequences have unequal lengths).
  double mean_lve = 0;
  for (const auto& q : scores) mean_lve += q.values.at("lve_codetalker");
  mean_lve /= static_cast<double>(scores.size());
  CHECK(!close(mean_lve, agg.at("lve_codetalker"), 1e-9));
  // Likewise FaceDiffuser's pooled MVE against lipbench's mean over sequences (the numpy port of
  // FaceDiffuser's code gave mve_pooled above; 4 sequences of 18 to 29 frames).
  CHECK(!close(agg.at("mve"), agg.at("mve_pooled"), 1e-9));
  CHECK_CLOSE(expected.at("aggregate").at("mve_pooled").get<double>(), agg.at("mve_pooled"));
}

}  // namespace LIPBENCH_UNITY_ID
