// `lipbench ablate ... --shard` and `lipbench leaderboard ... --shard` on the command line
// (docs/CLI.md, docs/SCALE.md "Sharded runs and sweeps"): listed in --help, the line a shard
// prints, the files it writes, and the refusals (exit 2, one line naming the flag or file, nothing
// written). The shards' contents and their merge are tested in process
// (tests/pipeline/ablate_shards_test.cpp, tests/pipeline/leaderboard_shards_test.cpp).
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

TEST_CASE("ablate and leaderboard --shard: help, a shard's line and files, refusals exit 2", "[cli][ablate][leaderboard][shard]") {
  test::ScratchDir dir("cli-sweep-shard");
  for (const char* cmd : {"ablate refs --help", "ablate stages --help", "leaderboard --help"}) {
    auto h = test::lipbench(cmd);
    CHECK(h.exit_code == 0);
    CHECK_THAT(h.out, Contains("--shard") && Contains(".shard-KKKK-of-NNNN.json"));
  }
  const std::string data = dir / "mini";
  REQUIRE(test::lipbench("synth --preset mini --out " + data + " -q").exit_code == 0);

  // ablate refs 1,2 has the jobs refs_1 and refs_2: shard 2/2 (array task 4 of 3-4) runs refs_2.
  const std::string abl = dir / "abl";
  const std::string ablate = "ablate refs --model " + test::kTinyModel + " --data " + data +
                             " --subject SynthTalk_000006_TA --refs 1,2 --epochs 2,2 --out " + abl;
  auto r = test::run("env SLURM_ARRAY_TASK_ID=4 SLURM_ARRAY_TASK_MIN=3 SLURM_ARRAY_TASK_COUNT=2 " + std::string(LIPBENCH_BIN) +
                     " " + ablate + " --shard auto");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "ran 1 job of the sweep (shard 2/2): refs_2 → " + abl + "/ablation.shard-0002-of-0002.json\n");
  CHECK(fs::exists(abl + "/results/refs_2.json"));
  CHECK(fs::is_directory(abl + "/pred/refs_2"));
  CHECK_FALSE(fs::exists(abl + "/results/refs_1.json"));
  CHECK_FALSE(fs::exists(abl + "/table1.json"));
  CHECK_FALSE(fs::exists(abl + "/figure1.png"));

  const std::string lb = dir / "lb";
  r = test::lipbench("leaderboard --data " + data + " --methods static,mean --out " + lb + " --shard 1/2");
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "scored 1 method (shard 1/2): mean → " + lb + "/leaderboard.shard-0001-of-0002.json\n");
  CHECK(fs::exists(lb + "/mean.json"));
  CHECK_FALSE(fs::exists(lb + "/static.json"));
  CHECK_FALSE(fs::exists(lb + "/leaderboard.json"));

  auto refused = [&](const std::string& args, const std::string& start, const std::string& target) {
    auto e = test::lipbench(args);
    INFO(args << "\n" << e.err);
    CHECK(e.exit_code == 2);
    CHECK_THAT(e.err, StartsWith("lipbench: " + start));
    CHECK(test::count_lines(e.err) == 1);
    CHECK_FALSE(fs::exists(target));
  };
  refused(ablate + " --shard 0/2", "--shard: the shard K of '0/2' must be in [1, 2]", abl + "/ablation.shard-0000-of-0002.json");
  refused(ablate + " --shard 1/3", abl + "/ablation.shard-0002-of-0002.json: is the result of a shard of another split",
          abl + "/ablation.shard-0001-of-0003.json");
  refused("ablate refs --model " + test::kTinyModel + " --data " + data +
              " --subject SynthTalk_000006_TA --refs 1,1 --epochs 2,2 --shard 1/2 --out " + dir / "abl_dup",
          "--refs: the count 1 is given twice", dir / "abl_dup");
  refused("leaderboard --data " + data + " --methods static,static --out " + dir / "lb_dup" + " --shard 1/2",
          "leaderboard methods: 'static' appears twice", dir / "lb_dup");
  refused("leaderboard --data " + data + " --methods static --out " + dir / "lb_bad" + " --shard x",
          "--shard: expected K/N", dir / "lb_bad");
}

}  // namespace LIPBENCH_UNITY_ID
