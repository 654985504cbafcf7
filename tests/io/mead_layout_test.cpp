// ProbTalk3D's 3D MEAD layout (io/mead_layout.hpp, layout "3dmead"): files written by numpy and
// split files in ProbTalk3D's format (tools/fixtures/mead_fixtures.py), whose expected.json lists
// the splits computed with ProbTalk3D's own selection code ported line by line.
#include <catch2/catch.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "core/error.hpp"
#include "io/dataset_loader.hpp"
#include "io/flame_model.hpp"
#include "io/mead_layout.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

/// A stand-in model: the loader reads only its vertex count, faces and template.
io::FlameModel small_model() {
  io::FlameModel m;
  m.source = "small";
  m.vertices = 4;
  m.v_template = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.faces = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

TEST_CASE("3D MEAD: names give subject, sentence, emotion and intensity by ProbTalk3D's tables", "[io][mead]") {
  const io::MeadName n = io::parse_mead_name("M003_028_3_1", "x.npy");
  CHECK(n.subject == "M003");
  CHECK(n.sequence == "028");
  CHECK(n.sentence == 28);
  CHECK(n.emotion == 3);
  CHECK(n.emotion_name() == "surprised");
  CHECK(n.intensity == 1);
  CHECK(n.intensity_name() == "level_2");
  // process_animation.py's emo_dict and intensity_dict, in code order
  CHECK(io::mead_emotions() == std::vector<std::string>{"neutral", "happy", "sad", "surprised", "fear", "disgusted", "angry", "contempt"});
  CHECK(io::mead_intensities() == std::vector<std::string>{"level_1", "level_2", "level_3"});
  CHECK_THROWS_AS(io::parse_mead_name("M003_028_8_1", "x.npy"), FormatError);
  CHECK_THROWS_WITH(io::parse_mead_name("M003_028_8_1", "x.npy"), Contains("x.npy") && Contains("emotion code '8'"));
  CHECK_THROWS_WITH(io::parse_mead_name("M003_028_1_3", "x.npy"), Contains("intensity code '3'"));
  CHECK_THROWS_WITH(io::parse_mead_name("M003_028_1_", "x.npy"), Contains("intensity code ''"));
  CHECK_THROWS_WITH(io::parse_mead_name("M003_28a_1_0", "x.npy"), Contains("sequence '28a' is not a number"));
  CHECK_THROWS_WITH(io::parse_mead_name("M003_028_1", "x.npy"), Contains("is not named <subject>_<seq>_<emotion>_<intensity>"));
  CHECK_THROWS_WITH(io::parse_mead_name("M003_028_1_0_0", "x.npy"), Contains("is not named"));
}

TEST_CASE("3D MEAD: ProbTalk3D's split files are read in their own format", "[io][mead]") {
  const std::string root = test::fixture("mead/datasets");
  test::require_fixture(root);
  const nlohmann::json exp = test::read_json(test::fixture("mead/expected.json"));
  const auto pred = io::read_mead_split_file(root + "/mead-splits-pred/test");
  CHECK(pred == exp["split_subjects"]["pred"].get<std::vector<std::string>>());
  const auto rest = io::read_mead_split_file(root + "/mead-splits-pred/rest");  // a blank line inside
  CHECK(rest == exp["split_subjects"]["rest"].get<std::vector<std::string>>());
  // the built-in lists are the files' (ProbTalk3D @ c7d157a)
  CHECK(io::mead_split_subjects().at("pred") == pred);
  CHECK(io::mead_split_subjects().at("rest") == rest);
  CHECK(io::mead_split_subjects().at("prior-val") == io::read_mead_split_file(root + "/mead-splits-prior/val"));
  CHECK(io::mead_split_subjects().at("prior-test") == io::read_mead_split_file(root + "/mead-splits-prior/test"));
  CHECK_THROWS_AS(io::read_mead_split_file(root + "/no-such-file"), InputError);
}

TEST_CASE("3D MEAD: the layout read from numpy's files, its splits as ProbTalk3D's loader selects them", "[io][mead]") {
  const std::string data = test::fixture("mead/datasets/mead");
  test::require_fixture(data);
  const nlohmann::json exp = test::read_json(test::fixture("mead/expected.json"));
  CHECK(io::detect_layout(data) == "3dmead");
  const io::FlameModel m = small_model();
  io::LoadOptions opt;
  opt.flame_model = &m;
  const Dataset d = io::load_dataset(data, opt);
  CHECK(d.layout == "3dmead");
  CHECK(d.fps == 25);
  REQUIRE(d.sequences.size() == exp["sequences"].size());
  for (const auto& [id, e] : exp["sequences"].items()) {
    INFO(id);
    const Sequence& s = d.sequences.at(id);
    CHECK(s.subject == e["subject"].get<std::string>());
    CHECK(s.vertices.frames == e["frames"].get<int64_t>());
    CHECK(s.vertices.vertices == 4);
    CHECK(s.vertices.data == nullptr);  // computed per sequence by the FLAME layer, never at load
    CHECK(fs::path(s.source).filename() == id + ".npy");
    const io::MeadName n = io::parse_mead_name(id, s.source);
    CHECK(n.sentence == e["sentence"].get<int>());
    CHECK(n.emotion_name() == e["emotion"].get<std::string>());
    CHECK(n.intensity_name() == e["intensity"].get<std::string>());
    REQUIRE(d.templates.count(s.subject));
    CHECK(d.templates.at(s.subject).positions == m.v_template);
  }
  CHECK(d.faces.size() == 2);
  REQUIRE(exp["splits"].size() == 7);
  for (const auto& [split, ids] : exp["splits"].items()) {
    INFO(split);
    const auto want = ids.get<std::vector<std::string>>();
    CHECK(io::split_ids(d, split) == want);
  }
}

TEST_CASE("3D MEAD: split files beside the data win over the built-in lists", "[io][mead]") {
  const std::string data = test::fixture("mead/custom/mead");
  test::require_fixture(data);
  const io::FlameModel m = small_model();
  io::LoadOptions opt;
  opt.flame_model = &m;
  const Dataset d = io::load_dataset(data, opt);
  CHECK(io::split_ids(d, "test") == std::vector<std::string>{"M003_037_0_0"});  // W009 is in the built-in list
}

TEST_CASE("3D MEAD: refusals name the file (bad code, name, width, no FLAME model)", "[io][mead]") {
  const std::string dir = test::fixture("mead");
  test::require_fixture(dir + "/bad.json");
  const nlohmann::json cases = test::read_json(dir + "/bad.json");
  REQUIRE(cases.size() == 5);
  const io::FlameModel m = small_model();
  io::LoadOptions opt;
  opt.flame_model = &m;
  int checked = 0;
  for (const auto& c : cases) {
    const std::string name = c["case"].get<std::string>();
    if (name == "nan") continue;  // found when the parameters are converted (preprocess/mead_layout)
    INFO(name);
    const std::string data = dir + "/bad_" + name;
    CHECK(io::detect_layout(data) == "3dmead");
    CHECK_THROWS_AS(io::load_dataset(data, opt), FormatError);
    CHECK_THROWS_WITH(io::load_dataset(data, opt), Contains(c["file"].get<std::string>()) && Contains(c["message"].get<std::string>()));
    ++checked;
  }
  CHECK(checked == 4);
  // Without a model: an OptionError naming flame_model, with the hint
  CHECK_THROWS_AS(io::load_dataset(dir + "/datasets/mead"), OptionError);
  CHECK_THROWS_WITH(io::load_dataset(dir + "/datasets/mead"), Contains("flame_model: ") && Contains("holds FLAME parameters") &&
                                                                  Contains("generic_model.pkl"));
}

}  // namespace LIPBENCH_UNITY_ID
