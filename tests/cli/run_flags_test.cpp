// `lipbench run`'s flags of the model families (docs/CLI.md "`lipbench run`"): listed in --help,
// and the refusals: exit 2, one line naming the flag, nothing written. The computations behind
// them are tested in process (tests/runner/families_test.cpp, tests/pipeline/run_test.cpp).
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
using Catch::StartsWith;

TEST_CASE("run --help lists the family flags", "[cli][run]") {
  auto r = test::lipbench("run --help");
  REQUIRE(r.exit_code == 0);
  for (const char* f : {"--arch", "--dataset", "--vqvae", "--config", "--condition-rule", "seen-self-unseen-all"})
    CHECK_THAT(r.out, Contains(f));
  r = test::lipbench("leaderboard --help");
  CHECK_THAT(r.out, Contains("--models"));
}

TEST_CASE("run: contradicting or unknown family and condition flags exit 2 naming the flag", "[cli][run]") {
  test::ScratchDir dir("run-flags");
  const std::string out = dir / "out";
  auto refused = [&](const std::string& args, const std::string& start) {
    auto r = test::lipbench("run --model " + test::kTinyModel + " " + args + " --out " + out);
    INFO(args << "\n" << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, StartsWith("lipbench: " + start));
    CHECK(test::count_lines(r.err) == 1);
    CHECK_FALSE(std::filesystem::exists(out));
  };
  refused("--data " + dir / "D --condition 1 --condition-rule seen-self-unseen-all", "--condition: picks one condition");
  refused("--data " + dir / "D --condition-rule everyone", "--condition-rule: 'everyone' is not a rule");
  refused("--data " + dir / "D --subject-onehot 1,0,0,0 --condition-rule seen-self-unseen-all", "--subject-onehot:");
  refused("--arch wav2lip --data " + dir / "D", "--arch: 'wav2lip' is not a model family");
  refused("--dataset multiface --data " + dir / "D", "--dataset: 'multiface'");
  refused("--dataset biwi --data " + dir / "D", "--dataset: biwi: Imitator runs the VOCASET set-up only");
  refused("--vqvae " + test::kTinyModel + " --data " + dir / "D", "--vqvae: is for CodeTalker");
  refused("--config " + dir / "c.yaml --data " + dir / "D", "--config: the model is a lipbench model file");
  refused("--arch faceformer --data " + dir / "D", test::kTinyModel + ": ");
  auto r = test::lipbench("leaderboard --data " + dir / "D --models tiny --out " + out);
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, StartsWith("lipbench: --models: 'tiny': give each model as NAME=FILE"));
}

}  // namespace LIPBENCH_UNITY_ID
