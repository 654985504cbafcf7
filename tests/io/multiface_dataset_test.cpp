// FaceDiffuser's Multiface layout and ScanTalk's converted sets (io/dataset_loader.hpp "multiface",
// "scantalk"); fixtures and expected values from tools/fixtures/multiface_fixtures.py (numpy ports
// of FaceDiffuser's evaluation/compute_objective_metrics.py and ScanTalk's src/compute_metrics.py).
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "io/dataset_loader.hpp"
#include "io/npy.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {
std::vector<int32_t> ints(const nlohmann::json& j) {
  std::vector<int32_t> v;
  for (const auto& x : j) v.push_back(x.get<int32_t>());
  return v;
}

void check_metrics(const nlohmann::json& j, const nlohmann::json& exp) {
  for (const char* m : {"lve_codetalker", "fdd_codetalker", "fdd_abs", "mve_pooled"}) {
    INFO(m);
    REQUIRE(j["metrics"].contains(m));
    CHECK(j["metrics"][m]["value"].get<double>() == Approx(exp[m].get<double>()).epsilon(1e-9));
  }
  CHECK(j["metrics"]["fdd_codetalker"]["region"]["name"] == "upper_face");
  CHECK_FALSE(j["metrics"].contains("lip_sync"));
}
}  // namespace

TEST_CASE("Multiface layout: FaceDiffuser's names, 30 fps, weight masks thresholded, its split",
          "[io][dataset][multiface]") {
  const std::string root = test::fixture("multiface/multiface");
  test::require_fixture(root);
  const nlohmann::json exp = test::read_json(test::fixture("multiface/expected.json"));
  CHECK(io::detect_layout(root) == "multiface");
  Dataset d = io::load_dataset(root);
  CHECK(d.layout == "multiface");
  CHECK(d.fps == 30);
  REQUIRE(d.sequences.size() == 7);
  CHECK(d.sequences.at("2_46").subject == "2");
  CHECK(d.sequences.at("2_46").sentence == "46");
  CHECK(d.sequences.at("03_41").subject == "3");  // two-digit file name, templates.pkl's key "3"
  CHECK(d.sequences.at("2_46").vertices.vertices == 60);
  REQUIRE(d.regions.size() == 4);
  CHECK(d.regions.at("lips").indices == ints(exp["lips"]));  // weight > 0.1 (vertex 5 is exactly 0.1)
  CHECK(d.regions.at("upper_face").indices == ints(exp["upper_face"]));  // weight > 0.4
  CHECK(d.regions.at("lve").indices == std::vector<int32_t>{2, 19, 20, 21});
  CHECK(d.regions.at("fdd").indices == std::vector<int32_t>{7, 8, 10, 11, 12});
  CHECK_FALSE(d.lip_pair.has_value());
  REQUIRE(exp["splits"].size() == 4);
  for (const auto& [split, ids] : exp["splits"].items()) {
    INFO(split);
    CHECK(io::split_ids(d, split) == ids.get<std::vector<std::string>>());
  }
  const io::LayoutDefaults ld = io::layout_defaults(d);
  CHECK(ld.pred_fps == 30);
  CHECK(ld.upper_face == "upper_face");
  CHECK(ld.lip_pair_optional);
}

TEST_CASE("Multiface layout: a weight file of the wrong length or with text names the file", "[io][dataset][multiface]") {
  test::ScratchDir dir("mf-bad");
  const std::string root = test::fixture("multiface/multiface");
  test::require_fixture(root);
  fs::copy(root, dir.path / "M", fs::copy_options::recursive);
  { std::ofstream(dir.path / "M" / "regions" / "forehead_mask.txt") << "0.5\n0.1\n"; }
  CHECK_THROWS_WITH(io::load_dataset(dir / "M"), Contains("forehead_mask.txt") && Contains("has 2 weights") && Contains("60 vertices"));
  { std::ofstream(dir.path / "M" / "regions" / "forehead_mask.txt") << "0.5\nabc\n"; }
  CHECK_THROWS_WITH(io::load_dataset(dir / "M"), Contains("forehead_mask.txt") && Contains("line 2 is not a number"));
}

TEST_CASE("eval on Multiface: --split test, FaceDiffuser's LVE, FDD, ABS FDD and Mean Vertex Error", "[io][multiface][eval]") {
  const std::string data = test::fixture("multiface/multiface"), pred = test::fixture("multiface/pred");
  test::require_fixture(data);
  test::require_fixture(pred);
  const nlohmann::json exp = test::read_json(test::fixture("multiface/expected.json"));
  test::ScratchDir dir("mf-eval");
  auto r = test::lipbench("eval --data " + data + " --pred " + pred + " --split test --json " + (dir / "r.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json j = test::read_json(dir / "r.json");
  CHECK(j["data"]["layout"] == "multiface");
  CHECK(j["data"]["fps"] == 30);
  CHECK(j["pred"]["fps"] == 30);
  check_metrics(j, exp);
  REQUIRE(j["sequences"].size() == 3);
  int64_t frames = 0;
  for (const auto& s : j["sequences"]) frames += s["frames"].get<int64_t>();
  CHECK(frames == exp["frames"].get<int64_t>());
  auto i = test::lipbench("inspect " + data);
  REQUIRE(i.exit_code == 0);
  CHECK_THAT(i.out, Contains("layout: \"multiface\"") && Contains("sequences_with_audio: 7"));
}

TEST_CASE("ScanTalk layout: Biwi_6's vertices/, templates/*.obj, index .npy regions, 25 fps, subject split",
          "[io][dataset][scantalk]") {
  const std::string root = test::fixture("scantalk/Biwi_6");
  test::require_fixture(root);
  const nlohmann::json exp = test::read_json(test::fixture("scantalk/expected.json"));
  CHECK(io::detect_layout(root) == "scantalk");
  Dataset d = io::load_dataset(root);
  CHECK(d.fps == 25);
  REQUIRE(d.sequences.size() == 4);  // F1_e01 skipped as ScanTalk's loader skips it (f[3] == 'e')
  CHECK_FALSE(d.sequences.count("F1_e01"));
  CHECK(d.sequences.at("F8_02").vertices.vertices == 45);
  REQUIRE(d.templates.size() == 3);
  CHECK(d.templates.at("M6").vertices == 45);
  CHECK(d.faces.size() == 43);  // triangles of the first template (F1.obj)
  REQUIRE(d.regions.size() == 2);
  CHECK(d.regions.at("lips").indices == std::vector<int32_t>{3, 4, 9, 10, 30, 31});
  CHECK(d.regions.at("upper_face").indices == std::vector<int32_t>{0, 1, 2, 40, 41, 44});
  REQUIRE(exp["splits"].size() == 2);
  for (const auto& [split, ids] : exp["splits"].items()) {
    INFO(split);
    CHECK(io::split_ids(d, split) == ids.get<std::vector<std::string>>());
  }
  CHECK_THROWS_WITH(io::split_ids(d, "val"), Contains("has: test, train"));  // no F7 or M5 here
  CHECK(io::layout_defaults(d).pred_fps == 25);

  // Subjects that are not BIWI's (ScanTalk's Multiface): no frame rate is known, --data-fps is needed.
  test::ScratchDir dir("st-mf");
  fs::copy(root, dir.path / "S", fs::copy_options::recursive);
  fs::rename(dir.path / "S" / "templates" / "F8.obj", dir.path / "S" / "templates" / "20181017.obj");
  CHECK_THROWS_WITH(io::load_dataset(dir / "S"), Contains("pass data_fps"));
  io::LoadOptions o;
  o.data_fps = 30;
  CHECK(io::load_dataset(dir / "S", o).fps == 30);
  // Float "indices" are refused, naming the file.
  fs::rename(dir.path / "S" / "templates" / "20181017.obj", dir.path / "S" / "templates" / "F8.obj");
  const float f[3] = {1.f, 2.f, 3.f};
  io::write_npy((dir.path / "S" / "mouth_indices.npy").string(), f, {3});
  CHECK_THROWS_WITH(io::load_dataset(dir / "S"), Contains("mouth_indices.npy"));
}

TEST_CASE("eval on ScanTalk's Biwi_6: --split test, ScanTalk's compute_metrics.py values", "[io][scantalk][eval]") {
  const std::string data = test::fixture("scantalk/Biwi_6"), pred = test::fixture("scantalk/pred");
  test::require_fixture(data);
  test::require_fixture(pred);
  const nlohmann::json exp = test::read_json(test::fixture("scantalk/expected.json"));
  test::ScratchDir dir("st-eval");
  auto r = test::lipbench("eval --data " + data + " --pred " + pred + " --split test --json " + (dir / "r.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json j = test::read_json(dir / "r.json");
  CHECK(j["data"]["layout"] == "scantalk");
  CHECK(j["pred"]["fps"] == 25);
  check_metrics(j, exp);
  REQUIRE(j["sequences"].size() == 3);
  int64_t frames = 0;
  for (const auto& s : j["sequences"]) frames += s["frames"].get<int64_t>();
  CHECK(frames == exp["frames"].get<int64_t>());
}

TEST_CASE("ScanTalk mesh templates keep their float64 values: FDD equals numpy's with the float64 templates",
          "[io][scantalk][eval][f64]") {
  const std::string data = test::fixture("scantalk64/Biwi_6"), pred = test::fixture("scantalk64/pred");
  test::require_fixture(data);
  test::require_fixture(pred);
  const nlohmann::json exp = test::read_json(test::fixture("scantalk64/expected.json"));
  // F1.obj, F8.ply (ascii), M6.ply (binary float64): every coordinate as the file holds it
  Dataset d = io::load_dataset(data);
  REQUIRE(exp["templates"].size() == 3);
  for (const auto& [s, values] : exp["templates"].items()) {
    INFO(s);
    const Template& t = d.templates.at(s);
    REQUIRE(t.positions_f64.size() == values.size());
    size_t rounded = 0;
    for (size_t i = 0; i < values.size(); ++i) {
      CHECK(t.positions_f64[i] == values[i].get<double>());
      rounded += static_cast<double>(t.positions[i]) != t.positions_f64[i];
    }
    CHECK(rounded == values.size());  // none of them is a float32 value
  }
  test::ScratchDir dir("st64-eval");
  auto r = test::lipbench("eval --data " + data + " --pred " + pred + " --split test --json " + (dir / "r.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json j = test::read_json(dir / "r.json");
  const double got = j["metrics"]["fdd_codetalker"]["value"].get<double>();
  const double f64 = exp["fdd_codetalker"].get<double>(), f32 = exp["fdd_codetalker_float32_template"].get<double>();
  // the fixture tells the two apart by far more than the comparison's tolerance
  REQUIRE(std::abs(f64 - f32) > 1e-8 * std::abs(f64));
  CHECK(std::abs(got - f64) <= 1e-11 * std::abs(f64));
  CHECK(std::abs(got - f32) > 1e-8 * std::abs(f64));
  CHECK(j["metrics"]["fdd_abs"]["value"].get<double>() == Approx(exp["fdd_abs"].get<double>()).epsilon(1e-11));
}

}  // namespace LIPBENCH_UNITY_ID
