// A filesystem problem is the user's, not lipbench's (issue #25, item 4): whatever command meets
// a std::filesystem error (a file where a folder must be made, say) exits 2 with one line naming
// the path, never 3 "internal error" (cli/main.cpp).
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

TEST_CASE("a filesystem error exits 2 with one line naming the path, not 3", "[cli][fs-error]") {
  test::ScratchDir dir("fs-error");
  const std::string data = test::fixture("dataset/faceformer");
  const std::string work = dir / "work";
  const std::string lb = "leaderboard --data " + data + " --methods static --work " + work + " --quiet --out ";
  auto first = test::lipbench(lb + (dir / "lb1"));
  INFO(first.err);
  REQUIRE(first.exit_code == 0);
  // the cached predictions' folder replaced by a file: leaderboard must make that folder again
  fs::remove_all(fs::path(work) / "static_test");
  std::ofstream(fs::path(work) / "static_test") << "in the way";
  auto r = test::lipbench(lb + (dir / "lb2"));
  CHECK(r.exit_code == 2);
  CHECK(r.err == "lipbench: " + work + "/static_test: Not a directory (cannot create directories)\n");
  CHECK_THAT(r.err, !Contains("internal error"));
}

}  // namespace LIPBENCH_UNITY_ID
