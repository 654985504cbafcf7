// The FLAME layer (preprocess/flame.hpp) and FLAME model files (io/flame_model.hpp), against the
// public PyTorch implementations run as written (tools/fixtures/flame_reference.py: FLAME_PyTorch
// @ 5a85f60 and smplx @ 1265df7) on the synthetic FLAME 2020 file of tools/fixtures/flame_fixtures.py.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "io/flame_model.hpp"
#include "io/npy.hpp"
#include "preprocess/flame.hpp"
#include "test_files.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

std::string fx(const std::string& name) { return std::string(LIPBENCH_FIXTURES) + "/flame/" + name; }
std::string committed(const std::string& name) { return std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/flame/" + name; }

/// params.npy's rows [shape 300, expression 100, global 3, neck 3, jaw 3, eyes 6, translation 3].
preprocess::FlameParams params_of(const io::NdArray& a) {
  REQUIRE(a.shape.size() == 2);
  REQUIRE(a.shape[1] == 418);
  const std::vector<float> v = a.to_float();
  const int64_t T = a.shape[0];
  preprocess::FlameParams p(T);
  p.shape_count = 300;
  p.expression_count = 100;
  auto block = [&](std::vector<float>& dst, int64_t from, int64_t width) {
    for (int64_t t = 0; t < T; ++t)
      for (int64_t k = 0; k < width; ++k) dst.push_back(v[static_cast<size_t>(t * 418 + from + k)]);
  };
  block(p.shape, 0, 300);
  block(p.expression, 300, 100);
  block(p.global_pose, 400, 3);
  block(p.neck_pose, 403, 3);
  block(p.jaw_pose, 406, 3);
  block(p.eye_pose, 409, 6);
  block(p.translation, 415, 3);
  return p;
}

double max_abs(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

/// Equal element for element (a bool: a failing CHECK does not print 15 000 floats).
bool same_floats(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

TEST_CASE("FLAME 2020's generic_model.pkl reads through the allow-listed unpickler: chumpy arrays, a csc J_regressor",
          "[preprocess][flame]") {
  test::require_fixture(fx("generic_model.pkl"));
  const io::FlameModel m = io::read_flame_model(fx("generic_model.pkl"));
  CHECK(m.vertices == 5023);
  CHECK(m.faces.size() == 9976);
  CHECK(m.shape_dirs == 400);
  CHECK(m.pose_dirs == 36);
  CHECK(m.joints == 5);
  CHECK(m.parents == std::vector<int32_t>{-1, 0, 1, 1, 1});  // the file stores 2**32 - 1 at 0
  CHECK(m.j_regressor_storage == "csc");
  CHECK(m.j_regressor_nonzeros == 60);  // 12 vertices per joint (flame_fixtures.py)
  // FLAME 2023's layout (plain arrays, scipy >= 1.8's module name, protocol 4) reads the same.
  const io::FlameModel n = io::read_flame_model(fx("flame2023.pkl"));
  CHECK(n.v_template == m.v_template);
  CHECK(n.shapedirs == m.shapedirs);
  CHECK(n.j_regressor == m.j_regressor);
  CHECK(n.weights == m.weights);
  CHECK(n.j_regressor_storage == "csc");
}

TEST_CASE("FLAME vertices equal FLAME_PyTorch's and smplx's, run as written", "[preprocess][flame]") {
  test::require_fixture(fx("generic_model.pkl"));
  const nlohmann::json ref = nlohmann::json::parse(test::slurp(committed("reference.json")));
  REQUIRE(ref["frames"] == 3);
  const io::FlameModel m = io::read_flame_model(fx("generic_model.pkl"));
  const preprocess::FlameParams p = params_of(io::read_npy(fx("params.npy")));
  const std::vector<float> v = preprocess::flame_vertices(m, p);
  REQUIRE(v.size() == 3u * 5023u * 3u);
  for (const char* impl : {"ref_flame_pytorch.npy", "ref_smplx.npy"}) {
    const io::NdArray r = io::read_npy(committed(impl));
    REQUIRE(r.shape == std::vector<int64_t>{3, 5023, 3});
    const double d = max_abs(v, r.to_float());
    std::printf("FLAME layer: max |lipbench - %s| = %.3g m\n", impl, d);
    CHECK(d <= 1e-6);
  }
  // The frames really move the mesh: the template (frame 0) and frames 1 and 2 differ by cm.
  const std::vector<float> tmpl = m.v_template;
  std::vector<float> f0(v.begin(), v.begin() + 5023 * 3), f2(v.begin() + 2 * 5023 * 3, v.end());
  CHECK(max_abs(f0, tmpl) <= 1e-7);
  CHECK(max_abs(f2, tmpl) > 0.05);
}

TEST_CASE("FLAME vertices do not depend on threads or chunking", "[preprocess][flame][unsanitized]") {
  test::require_fixture(fx("generic_model.pkl"));
  const io::FlameModel m = io::read_flame_model(fx("generic_model.pkl"));
  const preprocess::FlameParams p = params_of(io::read_npy(fx("params.npy")));
  const std::vector<float> a = preprocess::flame_vertices(m, p, 1, 64);
  CHECK(preprocess::flame_vertices(m, p, 2, 64) == a);
  CHECK(preprocess::flame_vertices(m, p, 2, 1) == a);
  CHECK(preprocess::flame_vertices(m, p, 1, 2) == a);
}

TEST_CASE("FLAME vertices of a sequence with a constant shape equal each frame computed alone",
          "[preprocess][flame][unsanitized]") {
  // The layer reuses a frame's sum over the shape directions for the next frames with the same
  // shape (pipeline/param_predictions.hpp's sequences): the result must be the frame's own, bit for
  // bit, across blocks (16 frames), chunks and threads. Frames 0-20 share one shape, 21-39 another.
  test::require_fixture(fx("generic_model.pkl"));
  const io::FlameModel m = io::read_flame_model(fx("generic_model.pkl"));
  const preprocess::FlameParams base = params_of(io::read_npy(fx("params.npy")));
  const int64_t T = 40;
  preprocess::FlameParams p(T);
  p.shape_count = 300;
  p.expression_count = 100;
  for (int64_t t = 0; t < T; ++t) {
    const int64_t src = t < 21 ? 1 : 2;
    for (int64_t k = 0; k < 300; ++k) p.shape.push_back(base.shape[static_cast<size_t>(src * 300 + k)]);
    for (int64_t k = 0; k < 100; ++k)
      p.expression.push_back(base.expression[static_cast<size_t>(((t + k) % 3) * 100 + k)] * (1.0f + 0.01f * static_cast<float>(t)));
    for (int64_t k = 0; k < 3; ++k) p.jaw_pose.push_back(0.01f * static_cast<float>(t % 7) + 0.001f * static_cast<float>(k));
  }
  const std::vector<float> all = preprocess::flame_vertices(m, p, 1, 64);
  const size_t N = static_cast<size_t>(m.vertices * 3);
  for (int64_t t = 0; t < T; ++t) {
    preprocess::FlameParams one(1);
    one.shape_count = 300;
    one.expression_count = 100;
    one.shape.assign(p.shape.begin() + t * 300, p.shape.begin() + (t + 1) * 300);
    one.expression.assign(p.expression.begin() + t * 100, p.expression.begin() + (t + 1) * 100);
    one.jaw_pose.assign(p.jaw_pose.begin() + t * 3, p.jaw_pose.begin() + (t + 1) * 3);
    const std::vector<float> v = preprocess::flame_vertices(m, one);
    INFO("frame " << t);
    CHECK(std::equal(v.begin(), v.end(), all.begin() + static_cast<std::ptrdiff_t>(static_cast<size_t>(t) * N)));
  }
  CHECK(preprocess::flame_vertices(m, p, 2, 7) == all);
  CHECK(preprocess::flame_vertices(m, p, 2, 17) == all);
}

TEST_CASE("FLAME model files that cannot be what they claim are refused, naming the file and the key",
          "[preprocess][flame]") {
  test::require_fixture(fx("bad.json"));
  const nlohmann::json cases = nlohmann::json::parse(test::slurp(fx("bad.json")));
  REQUIRE(cases.size() == 7);
  for (const auto& c : cases) {
    const std::string path = fx(c["file"].get<std::string>());
    INFO(path);
    try {
      io::read_flame_model(path);
      FAIL("no error");
    } catch (const FormatError& e) {
      CHECK(e.file() == path);
      CHECK_THAT(std::string(e.what()), Catch::Contains(c["message"].get<std::string>()));
    }
  }
  CHECK_THROWS_AS(io::read_flame_model(fx("no_such.pkl")), NotFoundError);
}

TEST_CASE("FLAME parameters that do not fit are refused, naming the block and the frame", "[preprocess][flame]") {
  test::require_fixture(fx("generic_model.pkl"));
  const io::FlameModel m = io::read_flame_model(fx("generic_model.pkl"));
  auto error = [&](const preprocess::FlameParams& p) -> std::string {
    try {
      preprocess::flame_vertices(m, p);
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  };
  preprocess::FlameParams p(2);
  p.jaw_pose = {0, 0, 0, 0, std::nanf(""), 0};
  CHECK(error(p) == "FLAME parameters: jaw pose of frame 1 is not finite (NaN or Inf)");
  p.jaw_pose = {0, 0, 0};
  CHECK(error(p) == "FLAME parameters: jaw pose holds 3 values, expected 2 frames x 3");
  p.jaw_pose.clear();
  p.expression_count = 101;
  p.expression.assign(2 * 101, 0.0f);
  CHECK(error(p) == "FLAME parameters: expression has 101 coefficients per frame, the model at most 100");
  // Zero parameters: the template itself, every frame.
  preprocess::FlameParams z(2);
  const std::vector<float> v = preprocess::flame_vertices(m, z);
  std::vector<float> f1(v.begin() + 5023 * 3, v.end());
  CHECK(max_abs(f1, m.v_template) <= 1e-7);
}

TEST_CASE("FLAME identities: the template plus the shape directions in order, and a known one changes no bit",
          "[preprocess][flame][unsanitized]") {
  // flame_identities sums v_template + Σ_k β_k · shapedirs_k in float32, k in order, a zero β
  // skipped (flame.hpp): written out here element by element. flame_vertices given such an
  // identity (eval's look-ahead, pipeline/param_predictions.hpp) must give the bits it gives alone,
  // whether the identity is that of its frames, of some of them, or of none.
  test::require_fixture(fx("generic_model.pkl"));
  const io::FlameModel m = io::read_flame_model(fx("generic_model.pkl"));
  const preprocess::FlameParams base = params_of(io::read_npy(fx("params.npy")));
  const int64_t N = m.vertices * 3;
  std::vector<std::vector<float>> shapes;
  for (int r = 0; r < 3; ++r) shapes.emplace_back(base.shape.begin() + r * 300, base.shape.begin() + (r + 1) * 300);
  shapes[2][7] = 0.0f;
  shapes.push_back(std::vector<float>(300, 0.0f));  // no identity: the template
  const std::vector<preprocess::FlameIdentity> ids = preprocess::flame_identities(m, shapes);
  REQUIRE(ids.size() == shapes.size());
  for (size_t i = 0; i < ids.size(); ++i) {
    std::vector<float> want = m.v_template;
    for (int64_t x = 0; x < N; ++x) {
      float acc = want[static_cast<size_t>(x)];
      for (int64_t k = 0; k < 300; ++k) {
        const float c = shapes[i][static_cast<size_t>(k)];
        if (c == 0.0f) continue;
        const float prod = c * m.shapedirs[static_cast<size_t>(k * N + x)];
        acc = acc + prod;
      }
      want[static_cast<size_t>(x)] = acc;
    }
    INFO("identity " << i);
    CHECK(ids[i].shape == shapes[i]);
    CHECK(same_floats(ids[i].mesh, want));
  }
  // 30 frames: 0-11 of shape 0, 12-29 of shape 1, each with its own expression and jaw.
  preprocess::FlameParams p(30);
  p.shape_count = 300;
  p.expression_count = 100;
  for (int64_t t = 0; t < 30; ++t) {
    const auto& sh = shapes[t < 12 ? 0 : 1];
    p.shape.insert(p.shape.end(), sh.begin(), sh.end());
    for (int64_t k = 0; k < 100; ++k) p.expression.push_back(base.expression[static_cast<size_t>((t % 3) * 100 + k)] * (0.5f + 0.05f * static_cast<float>(t)));
    for (int64_t k = 0; k < 3; ++k) p.jaw_pose.push_back(0.02f * static_cast<float>(t % 5) + 0.001f * static_cast<float>(k));
  }
  CHECK(preprocess::flame_identity_key(p, 0) == shapes[0]);
  CHECK(preprocess::flame_identity_key(p, 29) == shapes[1]);
  const std::vector<float> alone = preprocess::flame_vertices(m, p);
  for (size_t i = 0; i < ids.size(); ++i) {
    INFO("known identity " << i);
    CHECK(same_floats(preprocess::flame_vertices(m, p, 1, 64, &ids[i]), alone));
    CHECK(same_floats(preprocess::flame_vertices(m, p, 2, 7, &ids[i]), alone));
  }
  // A shape that is not 300 finite values is refused.
  CHECK_THROWS_AS(preprocess::flame_identities(m, {std::vector<float>(299, 0.0f)}), InputError);
  CHECK_THROWS_AS(preprocess::flame_identities(m, {std::vector<float>(300, std::nanf(""))}), InputError);
}

}  // namespace LIPBENCH_UNITY_ID
