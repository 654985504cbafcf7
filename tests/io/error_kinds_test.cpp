// The two kinds of InputError the readers tell apart (core/error.hpp, for the Python module's
// FileNotFound and UnsupportedFormat): NotFoundError for a path that does not exist,
// UnsupportedFormatError for a file of a kind lipbench does not read. The one-line texts are the
// ones the CLI printed before the kinds existed (written out here), and an existing but unusable
// path stays a plain InputError.
#include <catch2/catch.hpp>

#include <fstream>
#include <functional>
#include <string>

#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/dataset_loader.hpp"
#include "io/h5tree.hpp"
#include "io/mapped_file.hpp"
#include "io/mesh.hpp"
#include "io/npy.hpp"
#include "io/pickle.hpp"
#include "io/predictions.hpp"
#include "io/regions.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

enum class Kind { kNotFound, kUnsupported, kOtherInput, kNone };

struct Thrown {
  Kind kind = Kind::kNone;
  std::string what;
};

Thrown thrown(const std::function<void()>& f) {
  try {
    f();
  } catch (const NotFoundError& e) {
    return {Kind::kNotFound, e.what()};
  } catch (const UnsupportedFormatError& e) {
    return {Kind::kUnsupported, e.what()};
  } catch (const InputError& e) {
    return {Kind::kOtherInput, e.what()};
  }
  return {};
}

}  // namespace

TEST_CASE("a path that does not exist is a NotFoundError with the CLI's text") {
  test::ScratchDir dir("notfound");
  const std::string m = dir / "missing";
  struct Case {
    std::function<void()> call;
    std::string what;
  };
  const Case cases[] = {
      {[&] { io::read_npy(m + ".npy"); }, m + ".npy: cannot open: No such file or directory"},
      {[&] { io::MappedFile::open(m + ".npy"); }, m + ".npy: cannot open: No such file or directory"},
      {[&] { io::read_pickle(m + ".pkl"); }, m + ".pkl: cannot open: No such file or directory"},
      {[&] { io::read_mesh(m + ".obj"); }, m + ".obj: no such file"},
      {[&] { io::read_audio(m + ".wav"); }, m + ".wav: no such file"},
      {[&] { io::read_h5_tree(m + ".h5"); }, m + ".h5: cannot open: no such file"},
      {[&] { io::read_regions(m + ".json", 10); }, m + ".json: region file not found"},
      {[&] { io::detect_layout(m); }, m + ": no such file or folder"},
      {[&] { io::scan_predictions(m); }, m + ": prediction folder not found"},
  };
  for (const Case& c : cases) {
    const Thrown t = thrown(c.call);
    INFO(c.what);
    CHECK(t.kind == Kind::kNotFound);
    CHECK(t.what == c.what);
  }
}

TEST_CASE("a path that exists but cannot be used stays a plain InputError") {
  test::ScratchDir dir("notfound-exists");
  const std::string folder = dir / "folder.npy";
  std::filesystem::create_directories(folder);
  CHECK(thrown([&] { io::read_npy(folder); }).kind == Kind::kOtherInput);
  CHECK(thrown([&] { io::read_mesh(dir / "folder.npy"); }).kind == Kind::kOtherInput);
}

TEST_CASE("a file of a kind lipbench does not read is an UnsupportedFormatError with the CLI's text") {
  test::ScratchDir dir("unsupported");
  const std::string mesh = dir / "face.xyz", npy = dir / "one.npy";
  std::ofstream(mesh) << "v 0 0 0\n";
  std::ofstream(npy) << "not a store";
  Thrown t = thrown([&] { io::read_mesh(mesh); });
  CHECK(t.kind == Kind::kUnsupported);
  CHECK(t.what == mesh + ": unknown mesh extension '.xyz' (expected .obj, .ply, .off or .stl)");
  t = thrown([&] { io::scan_predictions(npy); });
  CHECK(t.kind == Kind::kUnsupported);
  CHECK(t.what == npy + ": predictions must be a folder (of .npy files and/or per-frame mesh folders) or a lipbench .h5 store");
  t = thrown([&] { io::detect_layout(npy); });
  CHECK(t.kind == Kind::kUnsupported);
  CHECK(t.what == npy + ": not a dataset: expected a folder (raw VOCASET, FaceFormer layout, external sequences) or a "
                        "lipbench .h5 store");
}

}  // namespace LIPBENCH_UNITY_ID
