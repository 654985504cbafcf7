// `report` where the user is (issue #25, item 4): the results' pred.path found from another
// folder (eval records abs_path; then the JSON's folder, then the current one), a missing one named
// with the JSON file and field; without a lip pair the lip-distance plots are skipped with a note;
// only sequences the results scored are plotted; a filesystem problem is exit 2 naming the path.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;
using test::read_json;
using test::slurp;

namespace {
const std::string kData = test::fixture("dataset/faceformer");
const std::string kBiwi = test::fixture("biwi/BIWI");
const std::string kBin = std::string(LIPBENCH_BIN);

using test::is_png;
using test::count_lines;

/// The lip_distance_<id>.png files in `dir`, as ids.
std::set<std::string> plotted(const std::string& dir) {
  std::set<std::string> ids;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("lip_distance_", 0) == 0 && e.path().extension() == ".png") {
      CHECK(is_png(e.path().string()));
      ids.insert(n.substr(13, n.size() - 13 - 4));
    }
  }
  return ids;
}
}  // namespace

TEST_CASE("report finds the results' predictions from any folder, and a missing one names the JSON and the field", "[reports][render][report-paths]") {
  test::ScratchDir dir("report-cwd");
  fs::create_directories(dir.path / "proj" / "out");
  fs::create_directories(dir.path / "other");
  fs::copy(test::fixture("eval/pred"), dir.path / "proj" / "out" / "p");
  // eval in proj/ with a relative --pred, as a user types it
  auto e = test::run("cd " + (dir / "proj") + " && " + kBin + " eval --data " + kData + " --pred out/p --json r.json --quiet");
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  const auto j = read_json(dir / "proj/r.json");
  CHECK(j["pred"]["path"] == "out/p");  // the key as before
  CHECK(j["pred"]["abs_path"] == (dir / "proj") + "/out/p");
  CHECK(j["data"]["path"] == kData);
  CHECK(j["data"]["abs_path"] == kData);

  // report from another folder: the recorded absolute path
  auto r = test::run("cd " + (dir / "other") + " && env -u DISPLAY " + kBin + " report --results ../proj/r.json --out rep --data " + kData);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(plotted(dir / "other/rep").size() == 2);

  // the project moved (abs_path is stale): relative to the JSON's own folder
  fs::rename(dir.path / "proj", dir.path / "moved");
  r = test::run("cd " + (dir / "other") + " && env -u DISPLAY " + kBin + " report --results ../moved/r.json --out rep2 --data " + kData);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(plotted(dir / "other/rep2").size() == 2);

  // a result without abs_path (an older lipbench): relative to the current folder as the last try
  auto old = read_json(dir / "moved/r.json");
  old["pred"].erase("abs_path");
  std::ofstream(dir / "old.json") << old.dump();
  r = test::run("cd " + (dir / "moved") + " && env -u DISPLAY " + kBin + " report --results ../old.json --out rep3 --data " + kData);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(plotted(dir / "moved/rep3").size() == 2);

  // gone: one line naming the JSON, the field, the value and where it was looked for; no folder made
  fs::remove_all(dir.path / "moved" / "out");
  r = test::run("cd " + (dir / "other") + " && env -u DISPLAY " + kBin + " report --results ../moved/r.json --out rep4 --data " + kData);
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: ../moved/r.json: pred.path 'out/p' (resolved to " + (dir / "proj") + "/out/p, " +
                     (dir / "moved") + "/out/p, " + (dir / "other") + "/out/p) does not exist; give the predictions with --pred\n");
  CHECK_FALSE(fs::exists(dir.path / "other" / "rep4"));
}

TEST_CASE("compare: results of one run from two folders differ in no provenance field", "[reports][report-paths]") {
  test::ScratchDir dir("report-cwd-compare");
  // the same relative --pred in two folders: pred.abs_path differs, nothing else
  fs::create_directories(dir.path / "a");
  fs::create_directories(dir.path / "b");
  fs::copy(test::fixture("eval/pred"), dir.path / "a" / "p");
  fs::copy(test::fixture("eval/pred"), dir.path / "b" / "p");
  for (const char* w : {"a", "b"})
    REQUIRE(test::run("cd " + (dir / w) + " && " + kBin + " eval --data " + kData + " --pred p --json rel.json --quiet").exit_code == 0);
  CHECK(read_json(dir / "a/rel.json")["pred"]["abs_path"] != read_json(dir / "b/rel.json")["pred"]["abs_path"]);
  auto c = test::lipbench("compare " + (dir / "a/rel.json") + " " + (dir / "b/rel.json") + " --strict-provenance");
  INFO(c.out << c.err);
  CHECK(c.exit_code == 0);
  CHECK_THAT(c.out + c.err, !Contains("abs_path") && !Contains("provenance differs"));
}

TEST_CASE("report without a lip pair skips the lip-distance plots with a note, and plots only scored sequences", "[reports][render][report-paths]") {
  test::ScratchDir dir("report-biwi");
  // A copy of the BIWI predictions whose train-split file is broken: eval --split test-a never
  // reads it, and neither may the report's plots and heat maps.
  fs::copy(test::fixture("biwi/pred"), dir.path / "pred");
  {
    std::ofstream(dir / "pred/F2_e01_condition_F2.npy", std::ios::binary | std::ios::trunc) << "not an npy file";
  }
  const std::string res = dir / "r.json";
  auto e = test::lipbench("eval --data " + kBiwi + " --pred " + (dir / "pred") + " --split test-a --json " + res + " --quiet");
  INFO(e.err);
  REQUIRE(e.exit_code == 0);

  // no lip pair for the BIWI mesh: as eval skips lip_sync, the report skips its plots and says so
  auto r = test::run("env -u DISPLAY " + kBin + " report --results " + res + " --out " + (dir / "a") + " --data " + kBiwi);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("note: no lip pair is known for the biwi mesh (V = 30); lip-distance plots skipped (pass "
                             "--lip-pair U,L or --landmarks)"));
  CHECK(plotted(dir / "a").empty());
  CHECK(fs::exists(dir / "a/report.md"));
  CHECK_THAT(r.out, Contains("(1 methods, 0 figures)"));

  // with a lip pair: exactly the result's sequences (the fixture's Test-A ids), not the folder's others
  r = test::run("env -u DISPLAY " + kBin + " report --results " + res + " --out " + (dir / "b") + " --data " + kBiwi +
                " --lip-pair 3,9 --plots 10 --heatmaps --mesh " + test::fixture("biwi/raw/rigid_scans/F2.obj"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  std::set<std::string> expected;
  const auto fixture = read_json(test::fixture("biwi/expected.json"));
  for (const auto& id : fixture["test_a_ids"]) expected.insert(id.get<std::string>());
  CHECK(expected.size() == 5);
  CHECK(plotted(dir / "b") == expected);
  CHECK(is_png(dir / "b/heatmap_pred_F2.png"));
}

TEST_CASE("report --out through a file exits 2 with one line naming the path", "[reports][report-paths]") {
  test::ScratchDir dir("report-fs");
  const std::string res = dir / "r.json";
  REQUIRE(test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --json " + res + " --quiet")
              .exit_code == 0);
  auto r = test::lipbench("report --results " + res + " --out " + res + "/sub");
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: " + res + "/sub: cannot create the output folder: Not a directory\n");
  CHECK(count_lines(r.err) == 1);
}

}  // namespace LIPBENCH_UNITY_ID
