#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "test_util.hpp"

using namespace lipbench;
using Catch::Contains;

TEST_CASE("inspect reads a Python-2-style FLAME_masks-like pickle", "[cli][inspect]") {
  auto r = test::lipbench("inspect " + test::fixture("regions/masks_p0.pkl") + " --json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  CHECK(j["type"] == "pickle");
  CHECK(j["content"]["type"] == "dict");
  CHECK(j["content"]["items"]["lips"]["type"] == "ndarray");
  CHECK(j["content"]["items"]["lips"]["dtype"] == "<i8");
  CHECK(j["content"]["items"]["lips"]["shape"] == nlohmann::json::array({6}));
  CHECK(j["content"]["items"]["lips"]["max"] == 12.0);
}

TEST_CASE("inspect reads the crafted Python-2 protocol-0 FLAME_masks pickle (cPickle opcodes)", "[cli][inspect]") {
  auto r = test::lipbench("inspect --json " + test::fixture("pickle/py2_flame_masks_p0.pkl"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = nlohmann::json::parse(r.out);
  const auto& lips = j["content"]["items"]["lips"];
  CHECK(lips["type"] == "ndarray");
  CHECK(lips["dtype"] == "<i8");
  CHECK(lips["shape"] == nlohmann::json::array({254}));  // FLAME's 254 entries (250 unique)
}

TEST_CASE("inspect summarises npy arrays, meshes, stores and audio", "[cli][inspect]") {
  auto npy = test::lipbench("inspect --json " + test::fixture("dataset/faceformer/vertices_npy/FaceTalk_170728_03272_TA_sentence22.npy"));
  REQUIRE(npy.exit_code == 0);
  auto j = nlohmann::json::parse(npy.out);
  CHECK(j["array"]["shape"] == nlohmann::json::array({31, 60}));
  CHECK(j["array"]["dtype"] == "<f4");
  auto mesh = test::lipbench("inspect --json " + test::fixture("dataset/external/actor_a/template.obj"));
  REQUIRE(mesh.exit_code == 0);
  CHECK(nlohmann::json::parse(mesh.out)["vertices"] == 20);
  auto wav = test::lipbench("inspect --json " + test::fixture("dataset/faceformer/wav/FaceTalk_170728_03272_TA_sentence22.wav"));
  REQUIRE(wav.exit_code == 0);
  CHECK(nlohmann::json::parse(wav.out)["sample_rate"] == 22000);
  auto text = test::lipbench("inspect " + test::fixture("regions/masks_p2.pkl"));
  CHECK(text.exit_code == 0);
  CHECK_THAT(text.out, Contains("lips"));
}

TEST_CASE("inspect of a bad file exits 2 naming it", "[cli][inspect]") {
  auto r = test::lipbench("inspect " + test::fixture("eval/hostile.pkl"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("hostile.pkl") && Contains("os.system"));
  auto r2 = test::lipbench("inspect /nonexistent/file.npy");
  CHECK(r2.exit_code == 2);
  CHECK_THAT(r2.err, Contains("/nonexistent/file.npy"));
}
