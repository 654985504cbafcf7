// pipeline::resolve_condition (lipbench run --condition) and needs_resampling in-process. The
// expected indices are written down here from the published lists: VOCASET's training subjects in
// docs/FORMATS.md's order (Imitator's default condition 2 = FaceTalk_170725_00137_TA), BIWI's
// train_subjects string of CodeTalker's config/BIWI/stage2.yaml ("F2 F3 F4 M3 M4 M5"), and the
// synthetic presets' SynthTalk_00000<k>_TA, k = index + 1 (tools/models/README.md).
#include <catch2/catch.hpp>

#include "core/error.hpp"
#include "pipeline/prediction_checks.hpp"
#include "pipeline/run_inputs.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

namespace {

runner::ImitatorConfig config(int classes, std::vector<std::string> subjects = {}) {
  runner::ImitatorConfig c;
  c.num_identity_classes = classes;
  c.train_subjects = std::move(subjects);
  return c;
}

std::string error_of(const std::string& cond, const runner::ImitatorConfig& c) {
  try {
    pipeline::resolve_condition(cond, c);
  } catch (const InputError& e) {
    CHECK(e.file() == "condition");
    return e.reason();
  }
  FAIL("no error for --condition " << cond);
  return "";
}

}  // namespace

TEST_CASE("resolve_condition: indices, and names of the known training splits with the model's class count",
          "[pipeline][run][condition]") {
  CHECK(pipeline::resolve_condition("2", config(8)).index == 2);
  CHECK(pipeline::resolve_condition("2", config(8)).source == "index");
  CHECK(pipeline::resolve_condition("FaceTalk_170725_00137_TA", config(8)).index == 2);
  CHECK(pipeline::resolve_condition("FaceTalk_170912_03278_TA", config(8)).index == 7);
  CHECK(pipeline::resolve_condition("M3", config(6)).index == 3);
  CHECK(pipeline::resolve_condition("F2", config(6)).index == 0);
  CHECK(pipeline::resolve_condition("SynthTalk_000004_TA", config(4)).index == 3);  // mini
  CHECK(pipeline::resolve_condition("SynthTalk_000002_TA", config(2)).index == 1);  // tiny
  CHECK(pipeline::resolve_condition("SynthTalk_000008_TA", config(8)).index == 7);  // full
  const auto c = pipeline::resolve_condition("SynthTalk_000001_TA", config(4));
  CHECK(c.name == "SynthTalk_000001_TA");
  CHECK_THAT(c.source, Contains("lipbench synth --preset mini"));
  CHECK_THAT(error_of("8", config(8)), Contains("outside") && Contains("0..7"));
  CHECK_THAT(error_of("FaceTalk_170725_00137_TA", config(4)), Contains("VOCASET") && Contains("8 subjects"));
  CHECK_THAT(error_of("SynthTalk_000005_TA", config(4)), Contains("0..3"));  // the mini val subject
}

TEST_CASE("resolve_condition: a config's train_subjects are the only names", "[pipeline][run][condition]") {
  const auto c = config(3, {"x", "y", "z"});
  CHECK(pipeline::resolve_condition("z", c).index == 2);
  CHECK(pipeline::resolve_condition("z", c).source == "model config (train_subjects)");
  CHECK(pipeline::resolve_condition("1", c).index == 1);
  CHECK_THAT(error_of("F2", c), Contains("train_subjects: x, y, z"));
}

TEST_CASE("ImitatorConfig reads train_subjects and refuses a list that does not fit the classes", "[pipeline][run][condition]") {
  const auto c = runner::ImitatorConfig::from_json(R"({"num_identity_classes": 2, "train_subjects": ["a", "b"]})", "m");
  CHECK(c.train_subjects == std::vector<std::string>{"a", "b"});
  CHECK_THROWS_WITH(runner::ImitatorConfig::from_json(R"({"num_identity_classes": 3, "train_subjects": ["a", "b"]})", "m"),
                    Contains("names 2 subjects") && Contains("3 identity classes"));
  CHECK_THROWS_WITH(runner::ImitatorConfig::from_json(R"({"num_identity_classes": 2, "train_subjects": ["a", "a"]})", "m"),
                    Contains("twice"));
  CHECK_THROWS_AS(runner::ImitatorConfig::from_json(R"({"num_identity_classes": 1, "train_subjects": [1]})", "m"),
                  FormatError);
  CHECK(runner::ImitatorConfig::from_json("{}", "m").to_json().find("train_subjects") == std::string::npos);
}

TEST_CASE("needs_resampling: only rates that neither strides to the other", "[pipeline][fps]") {
  CHECK(pipeline::needs_resampling(30, 25));
  CHECK(pipeline::needs_resampling(25, 30));
  CHECK(pipeline::needs_resampling(24, 30));
  CHECK_FALSE(pipeline::needs_resampling(30, 60));
  CHECK_FALSE(pipeline::needs_resampling(60, 30));
  CHECK_FALSE(pipeline::needs_resampling(25, 25));
  CHECK_FALSE(pipeline::needs_resampling(0, 25));
}

}  // namespace LIPBENCH_UNITY_ID
