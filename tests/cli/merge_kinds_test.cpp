// `lipbench merge` of the shards of run, leaderboard and ablate (docs/SCALE.md "Merge"): the files
// merge writes equal the unsharded job's, byte for byte once the command line is set aside; the
// oracle is the unsharded job itself. The merge functions are tested in process
// (tests/pipeline/run_shards_test.cpp, leaderboard_shards_test.cpp, ablate_shards_test.cpp); this
// file tests what `lipbench merge` adds: the kind recognised from the JSON, the files per flag,
// the refusals.
#include <catch2/catch.hpp>

#include <filesystem>
#include <regex>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
using Catch::StartsWith;
namespace fs = std::filesystem;

namespace {

/// A file's text with its recorded command line replaced by a placeholder ("command": "..." in
/// JSON, the provenance line of a Markdown or LaTeX table if it holds one).
std::string without_command(const std::string& path) {
  std::string s = test::slurp(path);
  s = std::regex_replace(s, std::regex("\"command\": *\"(\\\\.|[^\"\\\\])*\""), "\"command\": \"-\"");
  s = std::regex_replace(s, std::regex("lipbench (run|leaderboard|ablate|merge)[^\\n|`]*"), "lipbench ...");
  return s;
}

/// `text` with every `from` replaced by `to`: the unsharded job ran into another folder, which its
/// files name (the leaderboard's per-method work folders).
std::string moved(std::string text, const std::string& from, const std::string& to) {
  for (size_t at = 0; (at = text.find(from, at)) != std::string::npos; at += to.size()) text.replace(at, from.size(), to);
  return text;
}

}  // namespace

TEST_CASE("merge: run shard records make the unsharded run.json, the predictions byte-identical", "[cli][merge][shard][sweep]") {
  test::ScratchDir dir("cli-merge-run");
  const std::string data = dir / "mini";
  REQUIRE(test::lipbench("synth --preset mini --out " + data + " -q").exit_code == 0);
  const std::string run = "run --model " + test::kTinyModel + " --data " + data + " --split test --quiet";
  const std::string full = dir / "full", sh = dir / "sh";
  REQUIRE(test::lipbench(run + " --out " + full).exit_code == 0);
  for (const char* k : {"2/3", "1/3", "3/3"}) REQUIRE(test::lipbench(run + " --shard " + std::string(k) + " --out " + sh).exit_code == 0);

  const std::string recs = sh + "/run.shard-0003-of-0003.json " + sh + "/run.shard-0001-of-0003.json " + sh +
                           "/run.shard-0002-of-0003.json";
  auto r = test::lipbench("merge " + recs + " --json " + sh + "/run.json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "merged 3 run shard records\n");
  CHECK(without_command(sh + "/run.json") == moved(without_command(full + "/run.json"), full, sh));
  CHECK(test::read_json(sh + "/run.json").at("lipbench").at("command").get<std::string>().find("merge") != std::string::npos);
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(full)) {
    if (e.path().extension() != ".npy") continue;
    ++files;
    CHECK(test::slurp(e.path().string()) == test::slurp(sh + "/" + e.path().filename().string()));
  }
  CHECK(files == 6);
  // eval of the merged folder equals eval of the unsharded one (but the paths and the command).
  const std::string ea = dir / "a.json", eb = dir / "b.json";
  REQUIRE(test::lipbench("eval --data " + data + " --pred " + full + " --split test --quiet --json " + ea).exit_code == 0);
  REQUIRE(test::lipbench("eval --data " + data + " --pred " + sh + " --split test --quiet --json " + eb).exit_code == 0);
  nlohmann::json ja = test::read_json(ea), jb = test::read_json(eb);
  CHECK(ja.at("metrics") == jb.at("metrics"));
  CHECK(ja.at("prediction_provenance").at("model_sha256") == jb.at("prediction_provenance").at("model_sha256"));

  // A record missing; --csv for a kind without tables; a record beside an eval shard.
  const std::string none = dir / "none.json";
  auto e = test::lipbench("merge " + sh + "/run.shard-0001-of-0003.json " + sh + "/run.shard-0003-of-0003.json --json " + none);
  CHECK(e.exit_code == 2);
  CHECK_THAT(e.err, StartsWith("lipbench: ") && Contains("run.shard-0002-of-0003.json"));
  CHECK(test::count_lines(e.err) == 1);
  CHECK_FALSE(fs::exists(none));
  e = test::lipbench("merge " + recs + " --csv " + none);
  CHECK(e.exit_code == 2);
  CHECK(e.err == "lipbench: --csv: is written for eval, ablate and leaderboard shards, not for run shard records\n");
  CHECK_FALSE(fs::exists(none));
  e = test::lipbench("merge " + recs + " " + ea + " --json " + none);
  CHECK(e.exit_code == 2);
  CHECK_THAT(e.err, StartsWith("lipbench: " + ea + ": shard: not a run shard record result like"));
  CHECK_FALSE(fs::exists(none));
}

TEST_CASE("merge: leaderboard shards make leaderboard.json, .md and .csv of the unsharded leaderboard", "[cli][merge][shard][sweep]") {
  test::ScratchDir dir("cli-merge-leaderboard");
  const std::string data = dir / "mini";
  REQUIRE(test::lipbench("synth --preset mini --out " + data + " -q").exit_code == 0);
  const std::string lb = "leaderboard --data " + data + " --methods static,mean --quiet";
  const std::string full = dir / "full", sh = dir / "sh";
  auto r = test::lipbench(lb + " --out " + full);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  for (const char* k : {"1/2", "2/2"}) REQUIRE(test::lipbench(lb + " --shard " + std::string(k) + " --out " + sh).exit_code == 0);
  r = test::lipbench("merge " + sh + "/leaderboard.shard-0002-of-0002.json " + sh + "/leaderboard.shard-0001-of-0002.json --json " +
                     sh + "/leaderboard.json --markdown " + sh + "/leaderboard.md --csv " + sh + "/leaderboard.csv");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "merged 2 leaderboard shards\n");
  for (const char* f : {"leaderboard.json", "leaderboard.md", "leaderboard.csv"}) {
    INFO(f);
    REQUIRE(fs::exists(full + "/" + f));
    CHECK(without_command(sh + "/" + f) == moved(without_command(full + "/" + f), full, sh));
  }
  auto e = test::lipbench("merge " + sh + "/leaderboard.shard-0001-of-0002.json " + sh + "/leaderboard.shard-0002-of-0002.json --latex " +
                          dir / "t.tex");
  CHECK(e.exit_code == 2);
  CHECK(e.err == "lipbench: --latex: is written for ablate shards only, not for leaderboard shards\n");
}

TEST_CASE("merge: ablate shards make Table 1 of the unsharded sweep", "[cli][merge][shard][adapt][render]") {
  test::ScratchDir dir("cli-merge-ablate");
  const std::string data = dir / "mini";
  REQUIRE(test::lipbench("synth --preset mini --out " + data + " -q").exit_code == 0);
  const std::string ablate = "ablate refs --model " + test::kTinyModel + " --data " + data +
                             " --subject SynthTalk_000006_TA --refs 1,2 --epochs 2,2 --quiet";
  const std::string full = dir / "full", sh = dir / "sh";
  auto r = test::lipbench(ablate + " --out " + full);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  for (const char* k : {"1/2", "2/2"}) REQUIRE(test::lipbench(ablate + " --shard " + std::string(k) + " --out " + sh).exit_code == 0);
  r = test::lipbench("merge " + sh + "/ablation.shard-0001-of-0002.json " + sh + "/ablation.shard-0002-of-0002.json --json " + sh +
                     "/table1.json --markdown " + sh + "/table1.md --csv " + sh + "/table1.csv --latex " + sh + "/table1.tex");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "merged 2 ablate shards\n");
  for (const char* f : {"table1.json", "table1.md", "table1.csv", "table1.tex"}) {
    INFO(f);
    REQUIRE(fs::exists(full + "/" + f));
    CHECK(without_command(sh + "/" + f) == moved(without_command(full + "/" + f), full, sh));
  }
}

}  // namespace LIPBENCH_UNITY_ID
