// A build without the renderer (-DLIPBENCH_RENDER=OFF; the sanitized tree of `./run.sh sanitize`):
// every command that draws exits 2 before any work with one line saying so, and writes nothing.
// Tagged [norender]: registered only in such a build (tests/CMakeLists.txt).
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

TEST_CASE("without the renderer, plot, report --data and ablate exit 2 with one line and write nothing",
          "[cli][norender]") {
  REQUIRE_FALSE(LIPBENCH_HAS_RENDERER);
  test::ScratchDir dir("no-renderer");
  const std::string data = test::fixture("dataset/faceformer"), pred = test::fixture("eval/pred");
  const std::string seq = " --sequence FaceTalk_170728_03272_TA_sentence23";
  const struct {
    std::string command, args;
  } cases[] = {
      {"plot lip-distance", "--data " + data + " --pred " + pred + seq + " --out " + (dir / "out/p.png")},
      {"plot heatmap", "--data " + data + " --pred " + pred + " --subject FaceTalk_170728_03272_TA --out " + (dir / "out/h.png")},
      {"plot video", "--data " + data + " --pred " + pred + seq + " --out " + (dir / "out/v.mp4")},
      {"ablate stages", "--model " + test::kTinyModel + " --data " + data + " --subject FaceTalk_170728_03272_TA --out " +
                            (dir / "out/abl")},
  };
  for (const auto& c : cases) {
    auto r = test::lipbench(c.command + " " + c.args);
    INFO(c.command << ": " << r.err);
    CHECK(r.exit_code == 2);
    CHECK(r.err == "lipbench: " + c.command +
                       ": this build of lipbench has no renderer (configured with -DLIPBENCH_RENDER=OFF); to draw, "
                       "reconfigure with -DLIPBENCH_RENDER=ON (needs VTK, MPI and OpenCV) and rebuild\n");
    CHECK_FALSE(fs::exists(dir.path / "out"));
  }
  // report draws only with --data; without it, the tables are written as in every build
  test::ScratchDir res("no-renderer-eval");
  auto e = test::lipbench("eval --data " + data + " --pred " + pred + " --quiet --json " + (res / "r.json"));
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  auto r = test::lipbench("report --results " + (res / "r.json") + " --data " + data + " --bootstrap 0 --out " + (dir / "out/rep"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("lipbench: report --data: this build of lipbench has no renderer"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir.path / "out"));
  r = test::lipbench("report --results " + (res / "r.json") + " --bootstrap 0 --quiet --out " + (dir / "rep"));
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(fs::exists(dir.path / "rep/report.md"));
}

}  // namespace LIPBENCH_UNITY_ID
