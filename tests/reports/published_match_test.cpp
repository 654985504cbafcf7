// `report --published auto` and the "dataset"/"split" of a published table (reports/report.hpp):
// a table is put beside results measured on its dataset and split, and refused beside others.
// The tables here are test tables in a scratch folder (LIPBENCH_PUBLISHED_DIR), not published numbers.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {
std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void table(const fs::path& p, const std::string& name, const std::string& dataset, const std::string& split, double v) {
  nlohmann::json j = {{"name", name},
                      {"title", "Test table " + name},
                      {"source", "test fixture"},
                      {"dataset", dataset},
                      {"split", split},
                      {"columns", {{"lve_codetalker", "LVE"}}},
                      {"rows", {{{"method", "Method of " + name}, {"values", {{"lve_codetalker", v}}}}}}};
  std::ofstream(p) << j.dump();
}
}  // namespace

TEST_CASE("report --published auto: the BIWI test-a table beside a BIWI test-a result, the VOCASET one beside VOCASET",
          "[reports][published]") {
  const std::string biwi = test::fixture("biwi/BIWI"), voca = test::fixture("dataset/faceformer");
  test::require_fixture(biwi);
  test::require_fixture(voca);
  test::ScratchDir dir("pub-match");
  fs::create_directories(dir.path / "tables");
  table(dir.path / "tables" / "t-biwi.json", "t-biwi", "biwi", "test-a", 1.25);
  table(dir.path / "tables" / "t-voca.json", "t-voca", "vocaset", "test", 2.5);
  table(dir.path / "tables" / "t-biwi-b.json", "t-biwi-b", "biwi", "test-b", 3.75);
  auto e1 = test::lipbench("eval --quiet --data " + biwi + " --pred " + test::fixture("biwi/pred") + " --split test-a --json " + (dir / "b.json"));
  REQUIRE(e1.exit_code == 0);
  auto e2 = test::lipbench("eval --quiet --data " + voca + " --pred " + test::fixture("eval/pred") + " --split test --json " + (dir / "v.json"));
  REQUIRE(e2.exit_code == 0);
  const std::string env = "LIPBENCH_PUBLISHED_DIR=" + (dir / "tables") + " ";

  auto rb = test::run(env + LIPBENCH_BIN + " report --results " + (dir / "b.json") + " --out " + (dir / "rb") + " --published auto");
  INFO(rb.err);
  REQUIRE(rb.exit_code == 0);
  const std::string mb = slurp(dir.path / "rb" / "report.md");
  CHECK_THAT(mb, Contains("Test table t-biwi") && Contains("Measured on: biwi test-a") && Contains("Method of t-biwi"));
  CHECK_FALSE(mb.find("t-voca") != std::string::npos);
  CHECK_FALSE(mb.find("t-biwi-b") != std::string::npos);

  auto rv = test::run(env + LIPBENCH_BIN + " report --results " + (dir / "v.json") + " --out " + (dir / "rv") + " --published auto");
  REQUIRE(rv.exit_code == 0);
  const std::string mv = slurp(dir.path / "rv" / "report.md");
  CHECK_THAT(mv, Contains("Test table t-voca") && Contains("Measured on: vocaset test"));
  CHECK_FALSE(mv.find("t-biwi") != std::string::npos);

  // Named explicitly beside results on another dataset: refused, naming both.
  auto bad = test::run(env + LIPBENCH_BIN + " report --results " + (dir / "v.json") + " --out " + (dir / "rx") + " --published t-biwi");
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.err, Contains("'t-biwi' is for biwi test-a") && Contains("vocaset test"));
  // No matching table: a note, and the report without published rows.
  fs::remove(dir.path / "tables" / "t-voca.json");
  auto none = test::run(env + LIPBENCH_BIN + " report --results " + (dir / "v.json") + " --out " + (dir / "rn") + " --published auto");
  REQUIRE(none.exit_code == 0);
  CHECK_THAT(none.err, Contains("no published table") && Contains("vocaset test"));
  CHECK(slurp(dir.path / "rn" / "report.md").find("Published reference") == std::string::npos);
}

}  // namespace LIPBENCH_UNITY_ID
