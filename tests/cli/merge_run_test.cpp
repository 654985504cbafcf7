// `lipbench merge` of the shard records of `lipbench run --shard` (docs/SCALE.md "Slurm", "Sharded
// runs and sweeps"): the merged run.json equals the unsharded run's but for lipbench.command, byte
// for byte, and the shards' predictions are the unsharded ones; a missing shard is refused with one
// line and nothing written. The records' own checks are tested in process
// (tests/pipeline/run_shards_test.cpp); this is the command tools/slurm/run_eval.sh runs.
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

/// The file's text with the value of "command" (the first, the run record's lipbench.command) cut out.
std::string without_command(const std::string& path) {
  std::string text = test::slurp(path);
  const size_t at = text.find("\"command\": \"");
  REQUIRE(at != std::string::npos);
  const size_t end = text.find("\",\n", at);
  REQUIRE(end != std::string::npos);
  return text.erase(at, end - at);
}

TEST_CASE("merge: the records of run --shard give the unsharded run.json, a missing shard exits 2", "[cli][merge][shard][sweep]") {
  test::ScratchDir dir("cli-merge-run");
  const std::string data = dir / "mini";
  REQUIRE(test::lipbench("synth --preset mini --out " + data + " -q").exit_code == 0);
  const std::string run = "run --model " + test::kTinyModel + " --data " + data + " --split test --quiet";
  const std::string whole = dir / "whole", sharded = dir / "sharded";
  REQUIRE(test::lipbench(run + " --out " + whole).exit_code == 0);
  for (int k = 1; k <= 3; ++k) REQUIRE(test::lipbench(run + " --shard " + std::to_string(k) + "/3 --out " + sharded).exit_code == 0);

  // Shard 2 alone is refused, naming the record of a missing shard; nothing is written.
  auto r = test::lipbench("merge " + sharded + "/run.shard-0002-of-0003.json --json " + sharded + "/run.json");
  INFO(r.err);
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, StartsWith("lipbench: ") && Contains("run.shard-0001-of-0003.json"));
  CHECK(test::count_lines(r.err) == 1);
  CHECK_FALSE(fs::exists(sharded + "/run.json"));

  r = test::lipbench("merge " + sharded + "/run.shard-0003-of-0003.json " + sharded + "/run.shard-0001-of-0003.json " + sharded +
                     "/run.shard-0002-of-0003.json --json " + sharded + "/run.json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const nlohmann::json merged = test::read_json(sharded + "/run.json"), unsharded = test::read_json(whole + "/run.json");
  CHECK(merged.at("lipbench").at("command").get<std::string>().rfind(std::string(LIPBENCH_BIN) + " merge ", 0) == 0);
  CHECK(merged.at("inputs").at("sequences") == 6);
  CHECK(without_command(sharded + "/run.json") == without_command(whole + "/run.json"));
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(whole)) {
    if (e.path().extension() != ".npy") continue;
    CHECK(test::slurp(e.path().string()) == test::slurp(sharded + "/" + e.path().filename().string()));
    ++n;
  }
  CHECK(n == 6);
}

}  // namespace LIPBENCH_UNITY_ID
