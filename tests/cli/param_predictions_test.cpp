// `eval --pred-params LAYOUT --flame-model PATH` (#26) as a user runs it. The ground truth is what
// FLAME_PyTorch @ 5a85f60 computed from tools/fixtures/flame_fixtures.py's params.npy
// (tests/fixtures/flame/ref_flame_pytorch.npy); the prediction is that params.npy: every error is
// the distance between lipbench's FLAME layer and the public one (≤ 1e-6 m), and the result JSON
// records the layout and the model's SHA-256 as hashlib computed it.
#include <catch2/catch.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using Catch::Contains;

namespace {
namespace test = lipbench::test;
const std::string kE2E = test::fixture("flame_params/e2e");
const std::string kModel = test::fixture("flame/generic_model.pkl");
const std::string kFull = "flame:shape300,exp100,global3,neck3,jaw3,eyes6,trans3";

std::string eval_args(const std::string& pred, const std::string& extra) {
  return "eval --data " + kE2E + "/gt --data-fps 30 --pred-fps 30 --subject s01 --pred " + pred + " --region lips=" + kE2E +
         "/lips.txt,forehead=" + kE2E + "/upper.txt,eye_region=" + kE2E + "/upper.txt --lip-pair 3533,3509 --quiet " + extra;
}
}  // namespace

TEST_CASE("eval --pred-params scores FLAME parameters against FLAME_PyTorch's vertices of them", "[cli][params][unsanitized]") {
  test::ScratchDir dir("param-pred-eval");
  const std::string out = dir / "r.json";
  auto r = test::lipbench(eval_args(kE2E + "/pred", "--pred-params " + kFull + " --flame-model " + kModel + " --json " + out));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = test::read_json(out);
  REQUIRE(j["sequences"].size() == 1);
  CHECK(j["sequences"][0]["frames"] == 3);
  // lip_max and l2_face in mm, mve in m: lipbench's FLAME layer is within 1e-6 m of FLAME_PyTorch's
  CHECK(j["metrics"]["lip_max"]["unit"] == "mm");
  CHECK(j["metrics"]["lip_max"]["value"].get<double>() < 1e-3);
  CHECK(j["metrics"]["l2_face"]["value"].get<double>() < 1e-3);
  CHECK(j["metrics"]["mve"]["unit"] == "m");
  CHECK(j["metrics"]["mve"]["value"].get<double>() < 1e-6);
  const auto& p = j["pred"]["params"];
  CHECK(p["layout"] == kFull);
  CHECK(p["width"] == 418);
  CHECK(p["blocks"][6]["name"] == "trans");
  CHECK(p["blocks"][6]["columns"] == nlohmann::json::array({415, 418}));
  const auto ref = test::read_json(std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/flame/reference.json");
  CHECK(p["flame_model"]["sha256"] == ref["generic_model_sha256"]);
  CHECK(p["flame_model"]["path"] == kModel);
}

TEST_CASE("eval --pred-params refuses what cannot be meant: exit 2, one line", "[cli][params]") {
  struct Case {
    std::string extra, message;
  };
  const std::string pred = kE2E + "/pred";
  const std::vector<Case> cases = {
      {"--pred-params " + kFull, "lipbench: --flame-model: is needed with --pred-params " + kFull},
      {"--pred-params vocaset --flame-model " + kModel, "lipbench: --pred-params: unknown layout 'vocaset'"},
      {"--pred-params " + kFull + " --flame-model " + kModel + " --pred-units mm",
       "lipbench: --pred-params: FLAME parameters give vertices in metres, not offsets: drop --pred-units"},
      {"--pred-params 3dmead --flame-model " + kModel,
       pred + "/s01_a.npy: has 418 parameters per frame, but layout 3dmead is 403 wide (shape300 + exp100 + jaw3)"},
      {"--pred-params " + kFull + " --flame-model " + kE2E + "/nothing.pkl", kE2E + "/nothing.pkl"},
  };
  for (const auto& c : cases) {
    INFO(c.extra);
    auto r = test::lipbench(eval_args(pred, c.extra));
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.message));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  }
}

TEST_CASE("eval --pred-params refuses a FLAME model whose topology is not the data's", "[cli][params][unsanitized]") {
  // gt_small: the same sequence on 10 vertices; FLAME has 5023.
  auto r = test::lipbench("eval --data " + kE2E + "/gt_small --data-fps 30 --pred-fps 30 --subject s01 --metrics mve --pred " +
                          kE2E + "/pred --pred-params " + kFull + " --flame-model " + kModel + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("gives 5023 vertices, but the ground truth has"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
}

TEST_CASE("eval scores blendshape weights through the user's basis against numpy's vertices of them", "[cli][params][blendshapes]") {
  const std::string B = test::fixture("blendshapes");
  test::ScratchDir dir("blendshape-eval");
  const std::string out = dir / "r.json";
  const std::string common = "eval --data " + B + "/gt --data-fps 30 --pred-fps 30 --subject s01 --regions " + B +
                             "/lips.txt --lip-pair 0,1 --metrics lip_max,mve --quiet ";
  auto r = test::lipbench(common + "--pred " + B + "/pred --pred-params blendshapes:emotalk --basis " + B + "/basis.npz --json " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = test::read_json(out);
  CHECK(j["metrics"]["mve"]["value"].get<double>() < 1e-7);  // float32 against numpy's float64
  CHECK(j["pred"]["params"]["basis"]["sha256"] == test::read_json(B + "/sha256.json")["basis.npz"]);
  // a basis without one of the predictions' channels: exit 2, one line naming the basis
  auto bad = test::lipbench(common + "--pred " + B + "/pred --pred-params blendshapes:emotalk --basis " + B + "/bad/missing");
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.err, Contains(B + "/bad/missing: its channels are not the predictions' (blendshapes:emotalk): missing tongueOut"));
  CHECK(std::count(bad.err.begin(), bad.err.end(), '\n') == 1);
  // --basis without a blendshapes layout
  auto alone = test::lipbench(common + "--pred " + B + "/pred --basis " + B + "/basis.npz");
  CHECK(alone.exit_code == 2);
  CHECK_THAT(alone.err, Contains("--basis: is for blendshape predictions"));
}

TEST_CASE("report draws the lip distance of FLAME-parameter predictions with the result's own layout and model",
          "[cli][params][render]") {
  test::ScratchDir dir("param-pred-report");
  const std::string out = dir / "r.json";
  auto e = test::lipbench(eval_args(kE2E + "/pred", "--pred-params " + kFull + " --flame-model " + kModel + " --metrics lip_max,lip_sync --json " + out));
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  // no --pred-params: report reads pred.params of r.json (without it the 418-wide rows are not vertices)
  auto r = test::lipbench("report --results " + out + " --data " + kE2E + "/gt --data-fps 30 --regions " + kE2E +
                          "/lips.txt --lip-pair 3533,3509 --out " + (dir / "rep"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(std::filesystem::file_size(std::filesystem::path(dir / "rep") / "lip_distance_s01_a.png") > 1000);
}

}  // namespace LIPBENCH_UNITY_ID
