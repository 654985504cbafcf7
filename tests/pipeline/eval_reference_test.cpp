// pipeline::evaluate_predictions in-process against the independent numpy reference
// (tools/metrics_reference.py via tools/fixtures/eval_fixtures.py): every metric per sequence and
// aggregated, the provenance, thread counts, the options, bad input and NaN/Inf found however a
// frame is checked. tests/cli/eval_test.cpp keeps what the command line adds (the files it writes,
// exit 2 with one line on stderr, --help).
#include <catch2/catch.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "pipeline/evaluate.hpp"
#include "pipeline_test_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;
using test::read_json;

namespace {
const std::string kData = test::fixture("dataset/faceformer");
}  // namespace

TEST_CASE("evaluate_predictions matches the numpy reference for every metric, per sequence and aggregated",
          "[pipeline][eval]") {
  const auto run = pipeline::evaluate_predictions(test::eval_request(kData, test::fixture("eval/pred")));
  const auto exp = read_json(test::fixture("eval/expected.json"));
  const auto& j = run.json;
  // The loops below check what expected.json lists, so first require that it lists everything:
  // the metrics of tools/metrics_reference.py (METRICS) and the dataset fixture's 2 subjects ×
  // 2 sentences (tools/fixtures/dataset_fixtures.py). An empty file would otherwise pass.
  REQUIRE(exp["summary"].size() == 12);
  REQUIRE(exp["sequences"].size() == 4);
  for (auto& [name, v] : exp["summary"].items()) {
    INFO(name);
    REQUIRE(j["metrics"].contains(name));
    CHECK(j["metrics"][name]["value"].get<double>() == Approx(v.get<double>()).epsilon(1e-6));
  }
  REQUIRE(j["sequences"].size() == exp["sequences"].size());
  for (const auto& s : j["sequences"]) {
    const auto& e = exp["sequences"][s["id"].get<std::string>()];
    CHECK(s["frames"] == e["frames"]);
    CHECK(s["frames_dropped"] == e["frames_dropped"]);
    REQUIRE(e["metrics"].size() == 12);
    for (auto& [name, v] : e["metrics"].items()) {
      INFO(s["id"] << " " << name);
      CHECK(s["metrics"][name].get<double>() == Approx(v.get<double>()).epsilon(1e-6));
    }
  }
  // The outcome the CSV and Markdown writers read holds the same sequences.
  CHECK(run.outcome.sequences.size() == exp["sequences"].size());
  // provenance: units, dialects, aggregation, regions with size, de-duplication and hash
  CHECK(j["metrics"]["lip_max"]["unit"] == "mm");
  CHECK(j["metrics"]["lip_max"]["dialect"] == "imitator");
  CHECK(j["metrics"]["lve_codetalker"]["unit"] == "m^2");
  CHECK(j["metrics"]["lve_codetalker"]["aggregation"] == "pooled_frames");
  CHECK(j["metrics"]["lip_max"]["aggregation"] == "mean_over_sequences");
  CHECK(j["metrics"]["lip_max"]["region"]["size"] == exp["lips"]["size"]);
  CHECK(j["metrics"]["lip_max"]["region"]["deduplicated_from"] == exp["lips"]["deduplicated_from"]);
  CHECK(j["metrics"]["lip_max"]["region"]["sha256"] == exp["lips"]["sha256"]);
  CHECK(j["metrics"]["fdd_codetalker"]["region"]["sha256"] == exp["upper_face"]["sha256"]);
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["upper"] == 4);
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["lower"] == 6);
  CHECK(j["data"]["layout"] == "faceformer");
  CHECK(j["data"]["fps"] == 60.0);
  CHECK(j["pred"]["fps"] == 30.0);
}

TEST_CASE("evaluate_predictions is bit-identical for any thread count", "[pipeline][eval]") {
  std::vector<nlohmann::json> got;
  for (int t : {1, 2, 3}) {
    auto r = test::eval_request(kData, test::fixture("eval/pred"));
    r.threads = t;
    got.push_back(test::eval_result(r));
  }
  CHECK(got[0]["metrics"].dump() == got[1]["metrics"].dump());
  CHECK(got[0]["sequences"].dump() == got[1]["sequences"].dump());
  CHECK(got[0]["sequences"].dump() == got[2]["sequences"].dump());
}

TEST_CASE("evaluate_predictions options: metric subset, split, lip pair", "[pipeline][eval]") {
  auto r = test::eval_request(kData, test::fixture("eval/pred"));
  r.metrics = "lip_max,l2_face";
  r.split = "test";
  r.lip_pair = "3,5";
  const auto j = test::eval_result(r);
  CHECK(j["metrics"].size() == 2);
  // the fixture's test subject is FaceTalk_170809_00138_TA (VOCASET's standard split)
  CHECK(j["sequences"].size() == 2);
  for (const auto& s : j["sequences"]) CHECK(s["subject"] == "FaceTalk_170809_00138_TA");
  const auto exp = read_json(test::fixture("eval/expected.json"));
  for (const auto& s : j["sequences"])
    CHECK(s["metrics"]["lip_max"].get<double>() ==
          Approx(exp["sequences"][s["id"].get<std::string>()]["metrics"]["lip_max"].get<double>()).epsilon(1e-6));
  // an explicit lip pair changes lip_sync's provenance
  auto r2 = test::eval_request(kData, test::fixture("eval/pred"));
  r2.metrics = "lip_sync";
  r2.lip_pair = "3,5";
  CHECK(test::eval_result(r2)["metrics"]["lip_sync"]["lip_distance"]["source"] == "--lip-pair");
}

TEST_CASE("evaluate_predictions: bad input is an error naming the file", "[pipeline][eval][errors]") {
  struct Case {
    std::string pred, regions, metrics, lip_pair;
    double pred_fps;
    bool no_checks;
    std::string must_contain;
  };
  const std::string e = test::fixture("eval/");
  const std::vector<Case> cases = {
      {e + "nan", "", "all", "", 0, false, "NaN/Inf in vertex data at frame 3"},
      {e + "inf", "", "all", "", 0, false, "frame 5"},
      {e + "wrong_v", "", "all", "", 0, false, "FaceTalk_170728_03272_TA_sentence22.npy"},
      {e + "no_gt", "", "all", "", 0, false, "sentence99"},
      {e + "truncated", "", "all", "", 0, false, "FaceTalk_170728_03272_TA_sentence22.npy"},
      {e + "lying", "", "all", "", 0, false, "FaceTalk_170728_03272_TA_sentence22.npy"},
      {e + "garbage", "", "all", "", 0, false, "FaceTalk_170728_03272_TA_sentence22.npy"},
      {e + "empty", "", "all", "", 0, false, "no predictions"},
      {e + "conditions", "", "all", "", 0, false, "choose one with condition NAME"},
      {e + "does_not_exist", "", "all", "", 0, false, "does_not_exist"},
      {e + "pred", e + "regions_out_of_range.json", "all", "", 0, false, "index 20"},
      {e + "pred", e + "hostile.pkl", "all", "", 0, false, "os.system"},
      {e + "pred", e + "truncated.pkl", "all", "", 0, false, "truncated.pkl"},
      {e + "pred", "", "lip_maxx", "", 0, false, "lip_maxx"},
      {e + "pred", "", "all", "3", 0, false, "lip_pair: expected two non-negative integers"},
      {e + "pred", "", "all", "3,500", 0, false, "500"},
      // 25 fps cannot be aligned with 60 fps ground truth; the frame count fits 30 fps.
      {e + "pred", "", "all", "", 25, false, "try pred_fps 30"},
      {e + "pred", "", "all", "", 25, true, "integer ratio"},
  };
  REQUIRE(cases.size() == 18);
  for (const auto& c : cases) {
    auto r = test::eval_request(kData, c.pred);
    r.regions = c.regions;
    r.metrics = c.metrics;
    r.lip_pair = c.lip_pair;
    if (c.pred_fps > 0) test::with_pred_fps(r, c.pred_fps);
    r.no_sanity_checks = c.no_checks;
    INFO(c.pred << " " << c.regions << " " << c.metrics << " " << c.lip_pair << " " << c.pred_fps);
    CHECK_THAT(test::eval_error(r), Contains(c.must_contain));
  }
  CHECK_FALSE(fs::exists(e + "pwned"));  // the hostile pickle executed nothing
}

// The scorer proves most frames finite as it scores them and the others are scanned
// (stream_frames): whichever way a frame is checked, the error is the one a check-everything-first
// pass gives. Expected frames are where the fixture put the NaN.
TEST_CASE("evaluate_predictions: NaN/Inf is found however the frame is checked, and reported in file order",
          "[pipeline][eval][errors]") {
  const std::string e = test::fixture("eval/");
  const std::string id = "FaceTalk_170728_03272_TA_sentence22.npy";
  struct Case {
    std::string data, pred, metrics;
    int threads;
    std::string file, frame;
  };
  const std::vector<Case> cases = {
      // vertex 0 is not a lip vertex: LVE alone never reads it, the scan finds it
      {kData, e + "nan_outside_lips", "lve_codetalker", 2, "eval/nan_outside_lips/" + id, "frame 4"},
      {kData, e + "nan_outside_lips", "all", 2, "eval/nan_outside_lips/" + id, "frame 4"},
      // ground truth: frame 6 is compared (gt[::2] against prediction frame 3), frame 3 is not
      {e + "data_nan_gt", e + "pred", "all", 2, "data_nan_gt/vertices_npy/" + id, "frame 6"},
      {e + "data_nan_gt", e + "pred", "lve_codetalker", 2, "data_nan_gt/vertices_npy/" + id, "frame 6"},
      // a bad prediction frame (5) is reported before the bad ground-truth frame (6, aligned with 3)
      {e + "data_nan_gt", e + "nan_late", "all", 2, "eval/nan_late/" + id, "frame 5"},
      {e + "data_nan_gt", e + "nan_late", "all", 1, "eval/nan_late/" + id, "frame 5"},
  };
  REQUIRE(cases.size() == 6);
  for (const auto& c : cases) {
    auto r = test::eval_request(c.data, c.pred);
    r.metrics = c.metrics;
    r.threads = c.threads;
    INFO(c.data << " " << c.pred << " " << c.metrics << " threads " << c.threads);
    CHECK_THAT(test::eval_error(r), Contains(c.file) && Contains("NaN/Inf in vertex data at " + c.frame));
  }
  // the same data without the NaN scores (the checks do not refuse good frames)
  auto ok = test::eval_request(kData, e + "pred");
  ok.metrics = "lve_codetalker";
  CHECK(test::eval_result(ok)["metrics"].contains("lve_codetalker"));
}

TEST_CASE("evaluate_predictions: lip distance from barycentric landmarks 45/49 of a static embedding", "[pipeline][eval]") {
  auto r = test::eval_request(kData, test::fixture("eval/pred"));
  r.landmarks = test::fixture("eval/static_embedding.pkl");
  r.mesh = test::fixture("dataset/external/actor_a/template.obj");
  r.metrics = "lip_sync";
  const auto j = test::eval_result(r);
  const auto exp = read_json(test::fixture("eval/expected.json"));
  CHECK(j["metrics"]["lip_sync"]["value"].get<double>() == Approx(exp["lip_sync_landmarks"].get<double>()).epsilon(1e-6));
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["kind"] == "barycentric_landmarks");
  // a landmark number past int32 is refused (not wrapped around onto landmark 45)
  auto big = r;
  big.landmark_ids = "4294967341,49";
  CHECK_THAT(test::eval_error(big), Contains("static_embedding.pkl") && Contains("lip landmark 4294967341 is outside [0, 51)"));
  // without faces the landmarks cannot be placed
  auto nomesh = r;
  nomesh.mesh.clear();
  CHECK_THAT(test::eval_error(nomesh), Contains("mesh"));
}

TEST_CASE("evaluate_predictions: a condition is chosen by name", "[pipeline][eval]") {
  auto r = test::eval_request(kData, test::fixture("eval/conditions"));
  r.condition = "FaceTalk_170904_00128_TA";
  const auto j = test::eval_result(r);
  CHECK(j["pred"]["condition"] == "FaceTalk_170904_00128_TA");
  CHECK(j["sequences"].size() == 1);
}

TEST_CASE("evaluate_predictions: a missing regions file asks for --regions", "[pipeline][eval]") {
  test::ScratchDir dir("eval-noreg");
  fs::copy(kData, dir / "data", fs::copy_options::recursive);
  fs::remove(dir / "data/regions.json");
  auto r = test::eval_request(dir / "data", test::fixture("eval/pred"));
  CHECK_THAT(test::eval_error(r), Contains("regions"));
  // metrics that need no region still run
  r.metrics = "l2_face,mve";
  CHECK(test::eval_result(r)["metrics"].size() == 2);
}

}  // namespace LIPBENCH_UNITY_ID
