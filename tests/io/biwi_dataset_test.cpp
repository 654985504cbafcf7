// The processed BIWI layout (io/dataset_loader.hpp "biwi"), read as CodeTalker ships it; fixture written
// by tools/fixtures/biwi_fixtures.py (numpy + pickle), splits listed there from CodeTalker's rules.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "io/dataset_loader.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

TEST_CASE("BIWI layout: detected by its names, 25 fps, regions/ as lips and upper_face, CodeTalker's splits",
          "[io][dataset][biwi]") {
  const std::string root = test::fixture("biwi/BIWI");
  test::require_fixture(root);
  const nlohmann::json exp = test::read_json(test::fixture("biwi/expected.json"));
  CHECK(io::detect_layout(root) == "biwi");
  Dataset d = io::load_dataset(root);
  CHECK(d.layout == "biwi");
  CHECK(d.fps == 25);
  REQUIRE(d.sequences.size() == 12);
  const Sequence& s = d.sequences.at("F2_e37");
  CHECK(s.subject == "F2");
  CHECK(s.sentence == "e37");
  CHECK(s.fps == 25);
  CHECK(s.vertices.vertices == 30);
  REQUIRE(d.regions.size() == 2);
  CHECK(d.regions.at("lips").indices == std::vector<int32_t>{3, 4, 5, 9, 12});
  CHECK(d.regions.at("upper_face").indices == std::vector<int32_t>{0, 1, 2, 20, 21, 22, 25});
  CHECK(fs::path(d.regions_source).filename() == "regions");
  CHECK_FALSE(d.lip_pair.has_value());
  REQUIRE(exp["splits"].size() == 4);
  for (const auto& [split, ids] : exp["splits"].items()) {
    INFO(split);
    CHECK(io::split_ids(d, split) == ids.get<std::vector<std::string>>());
  }
  const io::LayoutDefaults ld = io::layout_defaults(d);
  CHECK(ld.pred_fps == 25);
  CHECK(ld.upper_face == "upper_face");
  CHECK(ld.lip_pair_optional);
  CHECK_THROWS_WITH(io::split_ids(d, "test"), Contains("has: test-a, test-b, train, val"));
}

TEST_CASE("BIWI layout: the VOCASET layouts keep their names and defaults", "[io][dataset][biwi]") {
  const std::string ff = test::fixture("dataset/faceformer");
  test::require_fixture(ff);
  CHECK(io::detect_layout(ff) == "faceformer");
  Dataset d = io::load_dataset(ff);
  CHECK(d.fps == 60);
  const io::LayoutDefaults ld = io::layout_defaults(d);
  CHECK(ld.pred_fps == 0);
  CHECK(ld.upper_face.empty());
  CHECK_FALSE(ld.lip_pair_optional);
}

TEST_CASE("BIWI layout: a non-BIWI name among BIWI names makes it a FaceFormer folder, a bad region index names the file",
          "[io][dataset][biwi]") {
  test::ScratchDir dir("biwi-detect");
  const std::string root = test::fixture("biwi/BIWI");
  test::require_fixture(root);
  fs::copy(root, dir.path / "B", fs::copy_options::recursive);
  fs::copy_file(dir.path / "B" / "vertices_npy" / "F2_e01.npy", dir.path / "B" / "vertices_npy" / "speaker_e01.npy");
  CHECK(io::detect_layout(dir / "B") == "faceformer");
  fs::remove(dir.path / "B" / "vertices_npy" / "speaker_e01.npy");
  CHECK(io::detect_layout(dir / "B") == "biwi");
  { std::ofstream(dir.path / "B" / "regions" / "fdd.txt") << "1, 2, 30"; }
  CHECK_THROWS_WITH(io::load_dataset(dir / "B"), Contains("fdd.txt") && Contains("index 30 outside [0, 30)"));
}

}  // namespace LIPBENCH_UNITY_ID
