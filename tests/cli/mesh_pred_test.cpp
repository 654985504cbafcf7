// `--pred` as a folder of per-frame meshes (#14), run as a user runs it. The meshes were written by
// numpy (tools/fixtures/mesh_pred_fixtures.py) from eval's .npy predictions, so scoring them must
// give the numpy reference's values (eval/expected.json, tools/metrics_reference.py). Mixed folders,
// every refusal and the plotted curve are tested in-process (tests/pipeline/mesh_pred_test.cpp).
#include <catch2/catch.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using Catch::Contains;
namespace fs = std::filesystem;

namespace {
const std::string kData = lipbench::test::fixture("dataset/faceformer");
const std::string kMeshes = lipbench::test::fixture("mesh_pred");
}  // namespace

TEST_CASE("eval scores a folder of per-frame meshes like the .npy predictions", "[cli][meshes]") {
  namespace test = lipbench::test;
  test::ScratchDir dir("mesh-pred-eval");
  for (const std::string set : {"good"}) {
    INFO(set);
    const std::string out = (dir / (set + ".json"));
    auto r = test::lipbench("eval --data " + kData + " --pred " + kMeshes + "/" + set + " --pred-fps 30 --json " + out + " --quiet");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    const auto exp = test::read_json(test::fixture("eval/expected.json"));
    const auto j = test::read_json(out);
    REQUIRE(exp["summary"].size() == 12);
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
    CHECK(j["pred"]["kind"] == "meshes");
  }
}

TEST_CASE("eval refuses a mesh folder with a changing vertex count: exit 2, one line naming the file", "[cli][meshes]") {
  namespace test = lipbench::test;
  const std::string id = "FaceTalk_170728_03272_TA_sentence22";
  auto r = test::lipbench("eval --data " + kData + " --pred " + kMeshes + "/wrong_v --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("lipbench: " + kMeshes + "/wrong_v/" + id + "/frame_7.obj: frame 7 has 19 vertices"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
}

}  // namespace LIPBENCH_UNITY_ID
