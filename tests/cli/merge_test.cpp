// `lipbench eval --shard` and `lipbench merge` run as a user runs them: the shards' files merged,
// in any order, equal the file of the unsharded `eval --json` byte for byte apart from the line of
// lipbench.command (the unsharded run is the oracle), and so do --csv and --markdown; --shard auto
// reads a Slurm array's variables; every refusal exits 2 with one line naming the file and the
// field, and writes nothing. The matrix of options is in tests/pipeline/shard_eval_test.cpp.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "core/sha256.hpp"
#include "test_cache.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

/// The synthetic tiny set and the static baseline's predictions of its train split, one removed
/// (a missing sequence).
std::string merge_data() {
  return test::cached_folder("merge_cli", sha256_file(LIPBENCH_BIN), [](const std::string& out) {
    auto ok = [](const std::string& args) {
      auto r = test::lipbench(args);
      INFO(args << "\n" << r.err);
      REQUIRE(r.exit_code == 0);
    };
    ok("synth --preset tiny --out " + out + "/tiny -q");
    ok("baseline fit static --data " + out + "/tiny --out " + out + "/static.safetensors --quiet");
    ok("baseline predict " + out + "/static.safetensors --data " + out + "/tiny --split train --quiet --out " + out + "/pred");
    fs::remove(out + "/pred/SynthTalk_000002_TA_sentence02.npy");
  });
}

/// A result file's bytes without its lipbench.command line (`    "command": "...",` in the
/// 2-space dump, the first such line).
std::string without_command_line(const std::string& path) {
  std::string text = test::slurp(path);
  const size_t at = text.find("\n    \"command\": ");
  REQUIRE(at != std::string::npos);
  const size_t end = text.find('\n', at + 1);
  REQUIRE(end != std::string::npos);
  return text.erase(at, end - at);
}

}  // namespace

TEST_CASE("merge of eval shards in any order writes the unsharded JSON, CSV and Markdown", "[cli][merge][shard]") {
  const std::string d = merge_data();
  test::ScratchDir dir("merge");
  const std::string eval = "eval --data " + d + "/tiny --pred " + d + "/pred --split train --protocol codetalker-vocaset --quiet";
  auto r = test::lipbench(eval + " --json " + (dir / "whole.json") + " --csv " + (dir / "whole.csv") + " --markdown " +
                          (dir / "whole.md"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  REQUIRE(test::read_json(dir / "whole.json")["missing"].size() == 1);
  for (int n : {2, 3, 5}) {  // 4 ids: N = 5 leaves one shard empty
    INFO("N = " << n);
    std::string files;
    for (int k = n; k >= 1; --k) {  // given to merge last shard first
      const std::string f = dir / ("s" + std::to_string(k) + ".json");
      r = test::lipbench(eval + " --shard " + std::to_string(k) + "/" + std::to_string(n) + " --json " + f);
      INFO(r.err);
      REQUIRE(r.exit_code == 0);
      files += " " + f;
    }
    r = test::lipbench("merge" + files + " --json " + (dir / "all.json") + " --csv " + (dir / "all.csv") + " --markdown " +
                       (dir / "all.md") + " --quiet");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK(without_command_line(dir / "all.json") == without_command_line(dir / "whole.json"));
    CHECK(test::slurp(dir / "all.csv") == test::slurp(dir / "whole.csv"));
    CHECK(test::slurp(dir / "all.md") == test::slurp(dir / "whole.md"));
    CHECK_THAT(test::slurp(dir / "all.json"), Contains("\"command\": \"" + std::string(LIPBENCH_BIN) + " merge"));
  }
  // Without --quiet, the summary of the merged result on stdout, as the unsharded eval prints it.
  const auto whole_run = test::lipbench(eval.substr(0, eval.size() - std::string(" --quiet").size()));
  REQUIRE(whole_run.exit_code == 0);
  REQUIRE_THAT(whole_run.out, Contains("lve_codetalker"));
  r = test::lipbench("merge " + (dir / "s1.json") + " " + (dir / "s2.json") + " " + (dir / "s3.json") + " " + (dir / "s4.json") +
                     " " + (dir / "s5.json"));
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == whole_run.out);
  CHECK_THAT(r.err, Contains("merged 5 eval shards: 3 scored files of 4 sequence ids"));
}

TEST_CASE("eval --shard auto reads the Slurm array task, and an empty shard still writes a shard JSON", "[cli][merge][shard]") {
  const std::string d = merge_data();
  test::ScratchDir dir("merge-auto");
  const std::string eval = "eval --data " + d + "/tiny --pred " + d + "/pred --split train --quiet";
  // --array=10-16:2 (4 tasks): task 14 is shard (14 - 10) / 2 + 1 = 3 of 4.
  auto r = test::run("SLURM_ARRAY_TASK_ID=14 SLURM_ARRAY_TASK_MIN=10 SLURM_ARRAY_TASK_STEP=2 SLURM_ARRAY_TASK_COUNT=4 " +
                     std::string(LIPBENCH_BIN) + " " + eval + " --shard auto --json " + (dir / "a.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  nlohmann::json j = test::read_json(dir / "a.json");
  CHECK(j["shard"]["index"] == 3);
  CHECK(j["shard"]["count"] == 4);
  r = test::lipbench(eval + " --shard auto");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--shard: 'auto' reads SLURM_ARRAY_TASK_ID, which is not set"));
  // 4 ids in 9 shards: floor(k * 4 / 9) is 0 for k = 0, 1, 2: shard 2/9 holds nothing.
  r = test::lipbench(eval + " --shard 2/9 --json " + (dir / "empty.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  j = test::read_json(dir / "empty.json");
  CHECK(j["sequences"].empty());
  CHECK(j["shard"]["shard_ids"].empty());
  CHECK(j["shard"]["index"] == 2);
  r = test::lipbench(eval + " --shard 3/2");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--shard: the shard K of '3/2' must be in [1, 2]"));
}

TEST_CASE("merge refuses with exit 2, one line naming the file and the field, and writes nothing", "[cli][merge][shard]") {
  const std::string d = merge_data();
  test::ScratchDir dir("merge-refuse");
  const std::string eval = "eval --data " + d + "/tiny --pred " + d + "/pred --split train --quiet";
  auto make = [&](const std::string& name, const std::string& extra) {
    auto r = test::lipbench(eval + " " + extra + " --json " + (dir / name));
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    return dir / name;
  };
  const std::string s1 = make("s1.json", "--shard 1/2"), s2 = make("s2.json", "--shard 2/2");
  const std::string t2 = make("t2.json", "--shard 2/3"), p2 = make("p2.json", "--shard 2/2 --protocol imitator-vocaset");
  const std::string m2 = make("m2.json", "--shard 2/2 --metrics lip_max"), r2 = make("r2.json", "--shard 2/2 --lips-region nose");
  const std::string u2 = make("u2.json", "--shard 2/2 --no-sanity-checks"), plain = make("plain.json", "");
  fs::create_directory_symlink(d + "/tiny", dir / "same_data");  // the same files under another path
  auto r0 = test::lipbench("eval --data " + (dir / "same_data") + " --pred " + d + "/pred --split train --quiet --shard 2/2 --json " +
                           (dir / "d2.json"));
  REQUIRE(r0.exit_code == 0);
  const std::string d2 = dir / "d2.json";
  nlohmann::json edited = test::read_json(s2);
  edited["shard"]["context"]["prediction_provenance"] = {{"model_sha256", "ab"}};
  const std::string h2 = dir / "h2.json";
  std::ofstream(h2) << edited.dump(2);
  edited = test::read_json(s2);
  edited["lipbench"]["version"] = "0.0.1";
  const std::string v2 = dir / "v2.json";
  std::ofstream(v2) << edited.dump(2);
  const std::string out = dir / "all.json";
  const std::vector<std::pair<std::string, std::string>> cases{
      {s1 + " " + s1, s1 + ": shard.index: shard 1/2 is also " + s1 + " (the shards overlap)"},
      {s2, s2 + ": shard.index: shard 1/2 is missing (given: 2)"},
      {s1 + " " + t2, t2 + ": shard.count: 3 shards, but " + s1 + " is of 2"},
      {s1 + " " + p2, p2 + ": protocol: not as in " + s1},
      {s1 + " " + m2, m2 + ": metrics: not as in " + s1},
      {s1 + " " + r2, r2 + ": regions.lips."},
      {s1 + " " + u2, u2 + ": pred.sanity_checks: not as in " + s1},
      {s1 + " " + d2, d2 + ": data.path: not as in " + s1},
      {s1 + " " + h2, h2 + ": prediction_provenance.model_sha256: ab, but " + s1 + " has null"},
      {s1 + " " + v2, v2 + ": lipbench.version: 0.0.1, but this lipbench is "},
      {plain, plain + ": shard: missing: not a shard result"},
      {s1 + " " + plain, plain + ": shard: not an eval shard result like " + s1},
  };
  for (const auto& [args, message] : cases) {
    INFO(args);
    auto r = test::lipbench("merge " + args + " --json " + out);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("lipbench: " + message));
    CHECK(test::count_lines(r.err) == 1);
    CHECK_FALSE(fs::exists(out));
  }
  auto r = test::lipbench("merge " + s1 + " " + s2 + " --json " + out);
  INFO(r.err);
  CHECK(r.exit_code == 0);  // the same two shards merge
  CHECK(fs::exists(out));
}

}  // namespace LIPBENCH_UNITY_ID
