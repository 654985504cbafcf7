// Predictions as a folder of per-frame meshes (#14) in-process. The meshes were written by numpy
// (tools/fixtures/mesh_pred_fixtures.py) from eval's .npy predictions, so scoring them must give
// the numpy reference's values (eval/expected.json, tools/metrics_reference.py) and the same
// lip-distance curve as the .npy folder. tests/cli/mesh_pred_test.cpp keeps one eval and one
// refusal as the command line shows them.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "pipeline/evaluate.hpp"
#include "pipeline/plot_data.hpp"
#include "pipeline_test_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

namespace {
const std::string kData = test::fixture("dataset/faceformer");
const std::string kMeshes = test::fixture("mesh_pred");
}  // namespace

TEST_CASE("evaluate_predictions scores a folder of per-frame meshes like the .npy predictions (in-process)",
          "[pipeline][meshes]") {
  const auto exp = test::read_json(test::fixture("eval/expected.json"));
  REQUIRE(exp["summary"].size() == 12);
  for (const std::string set : {"good", "mixed"}) {
    INFO(set);
    auto r = test::eval_request(kData, kMeshes + "/" + set);
    test::with_pred_fps(r, 30);
    const auto j = test::eval_result(r);
    for (auto& [name, v] : exp["summary"].items()) {
      INFO(name);
      CHECK(j["metrics"][name]["value"].get<double>() == Approx(v.get<double>()).epsilon(1e-6));
    }
    REQUIRE(j["sequences"].size() == 4);  // the folder without meshes is not a sequence
    for (const auto& s : j["sequences"]) {
      const auto& e = exp["sequences"][s["id"].get<std::string>()];
      CHECK(s["frames"] == e["frames"]);
      CHECK(s["metrics"]["lip_max"].get<double>() == Approx(e["metrics"]["lip_max"].get<double>()).epsilon(1e-6));
    }
    CHECK(j["pred"]["kind"] == (set == "good" ? "meshes" : "folder+meshes"));
  }
}

TEST_CASE("mesh folders with a changing vertex count, a repeated frame number or a clash are refused (in-process)",
          "[pipeline][meshes]") {
  const std::string id = "FaceTalk_170728_03272_TA_sentence22";
  CHECK_THAT(test::eval_error(test::eval_request(kData, kMeshes + "/wrong_v")),
             Contains(kMeshes + "/wrong_v/" + id + "/frame_7.obj: frame 7 has 19 vertices"));
  CHECK_THAT(test::eval_error(test::eval_request(kData, kMeshes + "/dup")),
             Contains(kMeshes + "/dup/" + id + ": mesh files") && Contains("same frame number 3"));
  CHECK_THAT(test::eval_error(test::eval_request(kData, kMeshes + "/clash")), Contains("given twice"));
}

TEST_CASE("the lip-distance curves of a mesh folder equal the .npy folder's (in-process)", "[pipeline][meshes][plot]") {
  auto r = test::eval_request(kData, "");
  const Dataset d = pipeline::load_for_plot(r);
  const std::string seq = "FaceTalk_170728_03272_TA_sentence23";
  const std::string npy = pipeline::curves_csv(pipeline::lip_distance_curves(r, d, {test::fixture("eval/pred")}, {"m"}, seq, true));
  const std::string mesh = pipeline::curves_csv(pipeline::lip_distance_curves(r, d, {kMeshes + "/good"}, {"m"}, seq, true));
  REQUIRE(test::count_lines(npy) > 10);  // a header and a row per frame
  CHECK(mesh == npy);
}

}  // namespace LIPBENCH_UNITY_ID
