// How commands write their outputs (issue 14): '-' is standard output, a FIFO or device (or a
// symlink to one) is written in place and never renamed over, --quiet keeps stdout empty. Run as
// a user runs them, through the shell. The /dev/stdout case is tested through a scratch symlink
// to a FIFO and through /proc/self/fd/1 — the same cases — so a regression can never replace the
// real /dev/stdout.
#include <catch2/catch.hpp>
#include <sys/stat.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {
const std::string kData = test::fixture("dataset/faceformer");
const std::string kEval = "eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --metrics lip_max,lve_codetalker";

/// The result JSON written the ordinary way, to compare the streamed ones with.
nlohmann::json reference_json(const test::ScratchDir& dir) {
  auto r = test::lipbench(kEval + " --quiet --json " + (dir / "ref.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  return test::read_json(dir / "ref.json");
}

/// Metrics and sequences (the command line in the provenance differs between runs).
std::string numbers(const nlohmann::json& j) { return j["metrics"].dump() + j["sequences"].dump(); }
}  // namespace

TEST_CASE("eval --json - writes the JSON alone on stdout", "[cli][output]") {
  test::ScratchDir dir("out-dash");
  const auto ref = reference_json(dir);
  auto r = test::lipbench(kEval + " --json - --csv " + (dir / "r.csv"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);  // the summary table would make this throw
  CHECK(numbers(j) == numbers(ref));
  CHECK_FALSE(fs::exists(dir / "-"));
  CHECK(fs::exists(dir / "r.csv"));
  // --csv - and --markdown - likewise
  auto c = test::lipbench(kEval + " --csv -");
  REQUIRE(c.exit_code == 0);
  CHECK(c.out.rfind("id,subject,frames,", 0) == 0);
  auto m = test::lipbench(kEval + " --markdown -");
  REQUIRE(m.exit_code == 0);
  CHECK(m.out.rfind("|", 0) == 0);
  CHECK_THAT(m.out, Contains("lip_max (mm)") && !Contains("sequences, gt"));
}

TEST_CASE("eval: two outputs on '-' is a usage error naming the flag, before any work", "[cli][output]") {
  test::ScratchDir dir("out-two");
  auto r = test::lipbench(kEval + " --json - --markdown - --csv " + (dir / "r.csv"));
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: --markdown: only one output can be '-' (standard output); --json already is\n");
  CHECK(r.out.empty());
  CHECK(fs::is_empty(dir.path));
}

TEST_CASE("eval --json through a symlink to a FIFO: streamed in place, link and FIFO survive", "[cli][output]") {
  test::ScratchDir dir("out-fifo");
  const auto ref = reference_json(dir);
  const std::string fifo = dir / "pipe", link = dir / "stdout", got = dir / "got.json";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  fs::create_symlink(fifo, link);  // what /dev/stdout → /proc/self/fd/1 → pipe is
  // The reader gives up after 20 s, so a missing fix (the link renamed over) fails, not hangs.
  auto r = test::run("timeout 20 cat " + fifo + " > " + got + " & " + std::string(LIPBENCH_BIN) + " " + kEval +
                     " --quiet --json " + link + "; rc=$?; wait; exit $rc");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(fs::is_symlink(fs::symlink_status(link)));
  CHECK(fs::is_fifo(fs::symlink_status(fifo)));
  CHECK(numbers(test::read_json(got)) == numbers(ref));
  CHECK(std::distance(fs::directory_iterator(dir.path), {}) == 4);  // ref.json, pipe, stdout, got.json
}

TEST_CASE("eval --json /proc/self/fd/1 (= /dev/stdout) lands on stdout, table left out", "[cli][output]") {
  // /proc/self/fd has no room for temp files, so without the fix this fails (exit 2) rather than
  // replacing anything. Stdout is a regular file (test::run redirects it) and then a pipe.
  test::ScratchDir dir("out-proc");
  const auto ref = reference_json(dir);
  auto r = test::lipbench(kEval + " --quiet --json /proc/self/fd/1");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(numbers(nlohmann::json::parse(r.out)) == numbers(ref));
  auto p = test::run(std::string(LIPBENCH_BIN) + " " + kEval + " --json /proc/self/fd/1 | cat");
  INFO(p.err);
  REQUIRE(p.exit_code == 0);
  CHECK(numbers(nlohmann::json::parse(p.out)) == numbers(ref));  // no summary table mixed in
}

TEST_CASE("quiet: nothing on stdout (eval, leaderboard), the summary is there without it", "[cli][output]") {
  test::ScratchDir dir("out-quiet");
  auto loud = test::lipbench(kEval + " --json " + (dir / "a.json"));
  REQUIRE(loud.exit_code == 0);
  CHECK_THAT(loud.out, Contains("lip_max") && Contains("mm"));
  auto q = test::lipbench(kEval + " --quiet --json " + (dir / "b.json"));
  REQUIRE(q.exit_code == 0);
  CHECK(q.out.empty());
  CHECK(fs::exists(dir / "b.json"));

  const std::string lb = "leaderboard --data " + kData + " --split test --methods static," + test::fixture("eval/pred") +
                         " --metrics lip_max --threads 1 --out ";
  auto l1 = test::lipbench(lb + (dir / "lb1"));
  INFO(l1.err);
  REQUIRE(l1.exit_code == 0);
  CHECK_THAT(l1.out, Contains("lip_max (mm)"));
  auto l2 = test::lipbench(lb + (dir / "lb2") + " --quiet");
  INFO(l2.err);
  REQUIRE(l2.exit_code == 0);
  CHECK(l2.out.empty());
  CHECK_THAT(test::slurp(dir / "lb2/leaderboard.md"), Contains("lip_max (mm)"));
}

TEST_CASE("compare --json - and --markdown -: the one chosen goes to stdout", "[cli][output]") {
  test::ScratchDir dir("out-cmp");
  reference_json(dir);
  const std::string ref = dir / "ref.json";
  auto j = test::lipbench("compare " + ref + " " + ref + " --json -");
  REQUIRE(j.exit_code == 0);
  CHECK(nlohmann::json::parse(j.out)["regression"] == false);
  auto m = test::lipbench("compare " + ref + " " + ref + " --markdown -");
  REQUIRE(m.exit_code == 0);
  CHECK(m.out.rfind("## lipbench compare", 0) == 0);
  CHECK(m.out.find("## lipbench compare", 1) == std::string::npos);  // once, not twice
  auto q = test::lipbench("compare " + ref + " " + ref + " --quiet");
  CHECK(q.exit_code == 0);
  CHECK(q.out.empty());
}

}  // namespace LIPBENCH_UNITY_ID
