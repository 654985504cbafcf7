// Mesh-folder predictions (#14): one folder per sequence, one mesh per frame, written by numpy
// (tools/fixtures/mesh_pred_fixtures.py) from the .npy predictions numpy wrote for eval
// (eval/pred). Loading a mesh folder must give exactly the .npy's float32 values, frame by frame
// in numeric order (frame_2 before frame_10), and ambiguous or inconsistent folders are refused.
#include <catch2/catch.hpp>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.hpp"
#include "io/predictions.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

const std::string kRoot = test::fixture("mesh_pred");

template <class E, class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  FAIL("no error thrown");
  return "";
}

/// Every float of `a` equals `b`'s (the meshes carry the npy's float32 values exactly).
void require_same(const VertexArray& a, const VertexArray& b) {
  REQUIRE(a.frames == b.frames);
  REQUIRE(a.vertices == b.vertices);
  for (int64_t t = 0; t < a.frames; ++t) {
    INFO("frame " << t);
    for (int64_t i = 0; i < 3 * a.vertices; ++i) REQUIRE(a.frame(t)[i] == b.frame(t)[i]);
  }
}

}  // namespace

TEST_CASE("mesh-folder predictions load as the .npy predictions, in numeric frame order", "[io][predictions][meshes]") {
  test::require_fixture(kRoot + "/good");
  const io::PredictionSet npy = io::scan_predictions(test::fixture("eval/pred"));
  const io::PredictionSet ps = io::scan_predictions(kRoot + "/good");
  CHECK(ps.kind == "meshes");
  REQUIRE(ps.by_id.size() == 4);
  // The folder without mesh files is not a sequence.
  CHECK(ps.by_id.count("FaceTalk_170728_03272_TA_sentence99") == 0);
  CHECK(std::find(ps.ignored.begin(), ps.ignored.end(), "FaceTalk_170728_03272_TA_sentence99") != ps.ignored.end());
  for (const auto& f : io::select_predictions(ps, "")) {
    INFO(f.id);
    CHECK(f.meshes);
    REQUIRE(npy.by_id.count(f.id) == 1);
    const VertexArray want = io::load_prediction(npy, npy.by_id.at(f.id).front(), 20);
    double fps = -1;
    const VertexArray got = io::load_prediction(ps, f, 20, true, &fps);
    CHECK(fps == 0);  // a mesh folder records no frame rate
    REQUIRE(got.frames > 10);
    require_same(got, want);
  }
}

TEST_CASE("a folder may mix .npy files and mesh folders, one id given both ways is refused", "[io][predictions][meshes]") {
  const io::PredictionSet ps = io::scan_predictions(kRoot + "/mixed");
  CHECK(ps.kind == "folder+meshes");
  REQUIRE(ps.by_id.size() == 4);
  int meshes = 0;
  for (const auto& f : io::select_predictions(ps, "")) meshes += f.meshes ? 1 : 0;
  CHECK(meshes == 2);
  const std::string clash = kRoot + "/clash";
  const std::string msg = error_of<InputError>([&] { io::scan_predictions(clash); });
  CHECK_THAT(msg, Contains(clash) && Contains("FaceTalk_170728_03272_TA_sentence22.npy") &&
                      Contains("mesh folder FaceTalk_170728_03272_TA_sentence22/") && Contains("given twice"));
}

TEST_CASE("mesh-folder predictions: ambiguous frame order and changing vertex counts are refused", "[io][predictions][meshes]") {
  const std::string id = "FaceTalk_170728_03272_TA_sentence22";
  auto load = [&](const std::string& name, int64_t expected_v) {
    const io::PredictionSet ps = io::scan_predictions(kRoot + "/" + name);
    return io::load_prediction(ps, ps.by_id.at(id).front(), expected_v);
  };
  std::string msg = error_of<FormatError>([&] { load("wrong_v", 20); });
  CHECK_THAT(msg, Contains(kRoot + "/wrong_v/" + id + "/frame_7.obj") && Contains("frame 7 has 19 vertices") &&
                      Contains("frame 0 (frame_0.obj) has 20"));
  msg = error_of<InputError>([&] { load("dup", 20); });
  CHECK_THAT(msg, Contains(kRoot + "/dup/" + id) && Contains("'frame_03.ply'") && Contains("'frame_3.obj'") &&
                      Contains("same frame number 3"));
  msg = error_of<InputError>([&] { load("nodigits", 20); });
  CHECK_THAT(msg, Contains(kRoot + "/nodigits/" + id) && Contains("'first.obj' has no frame number"));
  msg = error_of<InputError>([&] { load("stl", 20); });
  CHECK_THAT(msg, Contains("frame_0.stl") && Contains("STL frames are not read"));
  // The vertex count is checked against the data's from the first frame on.
  msg = error_of<FormatError>([&] { load("good", 21); });
  CHECK_THAT(msg, Contains(kRoot + "/good/" + id + "/frame_0.obj") && Contains("frame 0 has 20 vertices, expected 21"));
}

TEST_CASE("mesh-folder predictions: a non-finite coordinate names the frame's file", "[io][predictions][meshes]") {
  test::ScratchDir dir("mesh-pred-nan");
  const fs::path seq = dir.path / "FaceTalk_170728_03272_TA_sentence22";
  fs::create_directories(seq);
  std::ofstream(seq / "frame_0.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  std::ofstream(seq / "frame_1.obj") << "v 0 0 0\nv nan 0 0\nv 0 1 0\n";
  const io::PredictionSet ps = io::scan_predictions(dir.path.string());
  const std::string msg = error_of<FormatError>([&] { io::load_prediction(ps, ps.by_id.begin()->second.front(), 3); });
  CHECK_THAT(msg, Contains((seq / "frame_1.obj").string()));
}

}  // namespace LIPBENCH_UNITY_ID
