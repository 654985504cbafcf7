// The ordinary mistakes of a user (#14) as the command line shows them: a refused prediction exits 2
// with one line naming the file and writes nothing, the flags that correct it reach the job, and
// the warnings are printed on stderr. What the checks refuse and what the corrected runs score
// (against the numpy reference) is tested in-process in tests/pipeline/trust_test.cpp.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

const std::string kData = test::fixture("dataset/faceformer");
const std::string kTrust = test::fixture("trust");

/// The FaceFormer-layout fixture copied with a splits.json whose "test" split holds all 4 sequences.
std::string data_with_split(const test::ScratchDir& dir) {
  const fs::path d = dir.path / "data";
  fs::copy(kData, d, fs::copy_options::recursive);
  std::ofstream(d / "splits.json")
      << R"({"test": {"subjects": ["FaceTalk_170728_03272_TA", "FaceTalk_170809_00138_TA"]}})";
  return d.string();
}

}  // namespace

TEST_CASE("trust: a refused prediction exits 2 with one line naming the file and writes nothing, and --pred-units mm scores it",
          "[cli][trust]") {
  test::ScratchDir dir("trust-mm");
  auto r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/mm --json " + (dir / "r.json") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(kTrust + "/mm/") && Contains("looks like millimetres") &&
                        Contains("lipbench expects metres: pass --pred-units mm"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir / "r.json"));  // nothing half-written
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/mm --pred-units mm --json " + (dir / "r.json") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(test::read_json(dir / "r.json")["pred"]["units"] == "mm");
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/mm --pred-units km --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--pred-units: expected m, cm or mm"));
}

TEST_CASE("trust: --pred-offsets, --no-sanity-checks, --pred-fps, --data-fps and --condition reach the evaluation",
          "[cli][trust]") {
  test::ScratchDir dir("trust-flags");
  auto r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/offsets --pred-offsets --quiet");
  INFO(r.err);
  CHECK(r.exit_code == 0);
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/offsets --no-sanity-checks --json " +
                     (dir / "raw.json") + " --quiet");
  REQUIRE(r.exit_code == 0);
  CHECK(test::read_json(dir / "raw.json")["pred"]["sanity_checks"] == false);
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/fps60 --pred-fps 60 --data-fps 60 --json " +
                     (dir / "r.json") + " --quiet");
  REQUIRE(r.exit_code == 0);
  CHECK(test::read_json(dir / "r.json")["pred"]["fps"] == 60.0);
  r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/conditions") + " --condition all --json " +
                     (dir / "all.json") + " --quiet");
  REQUIRE(r.exit_code == 0);
  CHECK(test::read_json(dir / "all.json")["pred"]["condition"] == "all");
}

TEST_CASE("trust: missing sequences are a warning on stderr, and --require-complete exits 2 writing nothing", "[cli][trust]") {
  test::ScratchDir dir("trust-missing");
  const std::string data = data_with_split(dir);
  auto r = test::lipbench("eval --data " + data + " --pred " + kTrust + "/incomplete --split test --json " +
                          (dir / "r.json") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("warning: 1 ground-truth sequences"));
  CHECK(test::read_json(dir / "r.json")["missing"].size() == 1);
  r = test::lipbench("eval --data " + data + " --pred " + kTrust + "/incomplete --split test --require-complete --json " +
                     (dir / "c.json") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--require-complete: 1 ground-truth sequences of split 'test' have no prediction"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir / "c.json"));
}

TEST_CASE("trust: leaderboard --quiet prints no table, its methods' warnings go to stderr, a refused method exits 2",
          "[cli][trust][leaderboard]") {
  test::ScratchDir dir("trust-leaderboard");
  const std::string data = data_with_split(dir);
  auto r = test::lipbench("leaderboard --data " + data + " --split test --methods " + test::fixture("eval/pred") + "," + kTrust +
                          "/incomplete --out " + (dir / "lb") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.empty());  // --quiet: nothing on stdout
  CHECK(fs::exists(dir / "lb/leaderboard.md"));
  CHECK(fs::exists(dir / "lb/leaderboard.csv"));
  CHECK(fs::exists(dir / "lb/leaderboard.json"));
  CHECK_THAT(r.err, Contains("warning: incomplete: 1 ground-truth sequences of split 'test' have no prediction"));
  // --require-complete and --condition are the leaderboard's flags too.
  r = test::lipbench("leaderboard --data " + data + " --split test --methods " + kTrust + "/incomplete --require-complete --out " +
                     (dir / "lb2") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--require-complete"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  r = test::lipbench("leaderboard --data " + data + " --split test --methods " + test::fixture("eval/conditions") +
                     " --condition all --out " + (dir / "all") + " --quiet");
  REQUIRE(r.exit_code == 0);
  CHECK(test::read_json(dir / "all/conditions.json")["pred"]["condition"] == "all");
}

TEST_CASE("trust: plot refuses millimetres like eval", "[cli][trust][plot][render]") {
  test::ScratchDir dir("trust-plot");
  auto r = test::lipbench("plot lip-distance --data " + kData + " --pred " + kTrust + "/mm --sequence FaceTalk_170728_03272_TA_sentence22 --out " +
                          (dir / "p.png"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("looks like millimetres"));
  CHECK_FALSE(fs::exists(dir / "p.png"));
}

}  // namespace LIPBENCH_UNITY_ID
