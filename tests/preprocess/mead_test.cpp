// 3D MEAD's parameters → vertices (preprocess/mead_layout.hpp) against FLAME_PyTorch run as written
// (tests/fixtures/flame/ref_flame_pytorch.npy, tools/fixtures/flame_reference.py), the .npz form of
// a FLAME model (np.savez, tools/fixtures/flame_fixtures.py) against the pickle, and the refusals.
#include <catch2/catch.hpp>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "io/flame_model.hpp"
#include "io/mead_layout.hpp"
#include "io/npy.hpp"
#include "preprocess/mead_layout.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;

TEST_CASE("3D MEAD: columns 0:300 are shape, 300:400 expression, 400:403 jaw, every other pose zero", "[preprocess][mead]") {
  const int64_t T = 2;
  std::vector<float> p(static_cast<size_t>(T * 403));
  for (size_t i = 0; i < p.size(); ++i) p[i] = static_cast<float>(i);
  const preprocess::FlameParams f = preprocess::mead_flame_params(p.data(), T);
  REQUIRE(f.frames == T);
  REQUIRE(f.shape_count == 300);
  REQUIRE(f.expression_count == 100);
  REQUIRE(f.jaw_pose.size() == 6);
  CHECK(f.shape[0] == 0.0f);
  CHECK(f.shape[300 + 299] == 403.0f + 299);     // frame 1, coefficient 299
  CHECK(f.expression[0] == 300.0f);
  CHECK(f.expression[100 + 99] == 403.0f + 399);  // frame 1, expression 99
  CHECK(f.jaw_pose == std::vector<float>{400, 401, 402, 803, 804, 805});
  // param_to_vert.py's "neck pose" zeros are FLAME_PyTorch's global rotation; neck, eyes and
  // translation come from its zero buffers: all of them left empty (zero)
  CHECK(f.global_pose.empty());
  CHECK(f.neck_pose.empty());
  CHECK(f.eye_pose.empty());
  CHECK(f.translation.empty());
  // evaluation.py's conversion: zero shape, the first 50 expressions
  const preprocess::FlameParams e = preprocess::mead_flame_params(p.data(), T, {0, 50});
  CHECK(e.shape.empty());
  REQUIRE(e.expression.size() == 100);
  CHECK(e.expression[50] == 403.0f + 300);
}

TEST_CASE("3D MEAD: a FLAME model as .npz reads as the pickle, the 403 layout gives FLAME_PyTorch's vertices",
          "[preprocess][mead][flame]") {
  const std::string pkl = test::fixture("flame/generic_model.pkl"), npz = test::fixture("flame/generic_model.npz");
  const std::string frame = test::fixture("mead/flame_frame1_403.npy");
  test::require_fixture(npz);
  test::require_fixture(frame);
  const io::FlameModel a = io::read_flame_model(pkl), b = io::read_flame_model(npz);
  CHECK(b.vertices == 5023);
  CHECK(b.shape_dirs == 400);
  CHECK(b.joints == 5);
  CHECK(b.v_template == a.v_template);
  CHECK(b.shapedirs == a.shapedirs);
  CHECK(b.posedirs == a.posedirs);
  CHECK(b.j_regressor == a.j_regressor);
  CHECK(b.weights == a.weights);
  CHECK(b.parents == a.parents);
  CHECK(b.faces == a.faces);
  CHECK(b.j_regressor_storage == "dense");
  const VertexArray va = preprocess::mead_vertices(a, frame), vb = preprocess::mead_vertices(b, frame);
  REQUIRE(va.frames == 1);
  CHECK(va.to_vector() == vb.to_vector());
  // FLAME_PyTorch's output for the same frame (shape, expression and jaw; global, neck, eyes zero)
  const io::NdArray ref = io::read_npy(std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/flame/ref_flame_pytorch.npy");
  REQUIRE(ref.shape == std::vector<int64_t>{3, 5023, 3});
  const std::vector<float> r = ref.to_float(), v = va.to_vector();
  double worst = 0;
  for (size_t i = 0; i < v.size(); ++i) worst = std::max(worst, std::abs(static_cast<double>(v[i]) - r[5023 * 3 + i]));
  CHECK(worst <= 1e-6);
}

TEST_CASE("3D MEAD: NaN parameters name the file and the frame, a width other than 403 is refused", "[preprocess][mead]") {
  const std::string dir = test::fixture("mead");
  test::require_fixture(dir + "/bad_nan");
  io::FlameModel m;  // never reached: the parameters are checked first
  m.source = "unused";
  const std::string nan = dir + "/bad_nan/param/M003_001_0_0.npy";
  CHECK_THROWS_AS(preprocess::mead_vertices(m, nan), FormatError);
  CHECK_THROWS_WITH(preprocess::mead_vertices(m, nan), Contains(nan) && Contains("frame 2: parameter 350 (expression) is NaN"));
  const std::string wide = dir + "/bad_width/param/M003_001_0_0.npy";
  CHECK_THROWS_WITH(preprocess::mead_vertices(m, wide), Contains(wide) && Contains("has shape (1, 4, 400)"));
}

}  // namespace LIPBENCH_UNITY_ID
