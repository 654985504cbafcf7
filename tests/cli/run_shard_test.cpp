// `lipbench run --shard` on the command line (docs/CLI.md "`lipbench run`", docs/SCALE.md "Sharded
// runs and sweeps"): listed in --help, K/N and auto (a Slurm job array's variables), the
// refusals (exit 2, one line naming the flag or file, nothing written) and eval's note on a folder
// of unmerged shards. What the shards hold and their merge are tested in process
// (tests/pipeline/run_shards_test.cpp).
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
using Catch::StartsWith;
namespace fs = std::filesystem;

TEST_CASE("run --shard: K/N and auto write the shard's files and record, refusals exit 2 naming --shard", "[cli][run][shard]") {
  test::ScratchDir dir("cli-run-shard");
  auto help = test::lipbench("run --help");
  CHECK_THAT(help.out, Contains("--shard") && Contains("run.shard-KKKK-of-NNNN.json"));
  const std::string data = dir / "mini";
  REQUIRE(test::lipbench("synth --preset mini --out " + data + " -q").exit_code == 0);
  const std::string run = "run --model " + test::kTinyModel + " --data " + data + " --split test";

  // Task 1 of the array 0-1 (MIN 0, COUNT 2) is shard 2/2: the last 3 of the 6 sorted test sequences.
  const std::string out = dir / "pred";
  auto r = test::run("env SLURM_ARRAY_TASK_ID=1 SLURM_ARRAY_TASK_MIN=0 SLURM_ARRAY_TASK_COUNT=2 " +
                     std::string(LIPBENCH_BIN) + " " + run + " --shard auto --out " + out);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, StartsWith("predicted 3 of the 6 sequences of split 'test' (shard 2/2) in 3 files"));
  CHECK_THAT(r.out, Contains(out + "/run.shard-0002-of-0002.json"));
  const nlohmann::json rec = test::read_json(out + "/run.shard-0002-of-0002.json");
  CHECK(rec.at("shard").at("sequences") == nlohmann::json({"SynthTalk_000006_TA_sentence24", "SynthTalk_000006_TA_sentence25",
                                                            "SynthTalk_000006_TA_sentence26"}));
  CHECK(rec.at("lipbench").at("command").get<std::string>().find("--shard auto") != std::string::npos);
  CHECK_FALSE(fs::exists(out + "/run.json"));
  for (const char* id : {"24", "25", "26"}) CHECK(fs::exists(out + "/SynthTalk_000006_TA_sentence" + std::string(id) + ".npy"));
  CHECK_FALSE(fs::exists(out + "/SynthTalk_000006_TA_sentence21.npy"));
  r = test::lipbench(run + " --shard 1/2 --quiet --out " + out);
  CHECK(r.exit_code == 0);
  CHECK(r.out.empty());
  CHECK(fs::exists(out + "/SynthTalk_000006_TA_sentence21.npy"));

  // eval of the folder before the merge: scored, with a note pointing to lipbench merge.
  r = test::lipbench("eval --data " + data + " --pred " + out + " --split test");
  CHECK(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("no run.json") && Contains("lipbench merge " + out + "/run.shard-*.json"));

  auto refused = [&](const std::string& args, const std::string& start, const std::string& target) {
    auto e = test::lipbench(args);
    INFO(args << "\n" << e.err);
    CHECK(e.exit_code == 2);
    CHECK_THAT(e.err, StartsWith("lipbench: " + start));
    CHECK(test::count_lines(e.err) == 1);
    CHECK_FALSE(fs::exists(target));
  };
  const std::string none = dir / "none";
  refused(run + " --shard 2-4 --out " + none, "--shard: expected K/N", none);
  refused(run + " --shard 5/4 --out " + none, "--shard: the shard K", none);
  refused(run + " --shard auto --out " + none, "--shard: 'auto' reads SLURM_ARRAY_TASK_ID", none);
  refused("run --model " + test::kTinyModel + " --audio x.wav --template t.npy --shard 1/2 --out " + none + ".npy",
          "--shard: splits the sequences of a dataset split", none + ".npy");
  refused(run + " --shard 1/3 --out " + out, out + "/run.shard-0001-of-0002.json: is the record of a shard of another split",
          out + "/run.shard-0001-of-0003.json");
}

}  // namespace LIPBENCH_UNITY_ID
