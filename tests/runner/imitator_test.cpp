// The in-house Imitator runner against the independent PyTorch reference (tools/reference_imitator.py,
// fixtures by tools/fixtures/imitator_fixtures.py): intermediate activations and vertices.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "io/npy.hpp"
#include "runner/imitator.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using runner::ImitatorModel;

namespace {

std::vector<float> npy(const std::string& path) { return io::read_npy(path).to_float(); }

struct Diff {
  double max_abs = 0, ref_max = 0;
};

Diff diff(const std::vector<float>& got, const std::vector<float>& want) {
  REQUIRE(got.size() == want.size());
  Diff d;
  for (size_t i = 0; i < got.size(); ++i) {
    d.max_abs = std::max(d.max_abs, std::abs(double(got[i]) - want[i]));
    d.ref_max = std::max(d.ref_max, std::abs(double(want[i])));
  }
  return d;
}

std::string case_dir(const std::string& name) { return test::fixture("imitator/" + name); }

/// Compares every traced activation of `name` with PyTorch; returns the predicted vertices.
std::vector<float> check_case(const std::string& name, const std::string& model_path = "") {
  const std::string dir = case_dir(name);
  INFO("case " << name);
  REQUIRE(std::filesystem::exists(dir + "/case.json"));
  auto meta = test::read_json(dir + "/case.json");
  ImitatorModel m = ImitatorModel::load(model_path.empty() ? dir + "/model.safetensors" : model_path);
  std::vector<float> audio = npy(dir + "/audio.npy"), templ = npy(dir + "/template.npy");
  CHECK(m.output_frames(audio.size()) == meta["t30"].get<int>());
  runner::Trace tr;
  std::vector<float> verts = m.predict(audio.data(), audio.size(), templ.data(), meta["condition"].get<int>(), &tr);
  CHECK(tr.t50 == meta["t50"].get<int>());
  CHECK(tr.t30 == meta["t30"].get<int>());
  // Each stage within float32 rounding of PyTorch's, relative to the activation's magnitude,
  // so a failure says where the computation first departs.
  for (auto [stage, got] : std::vector<std::pair<std::string, const std::vector<float>*>>{
           {"cnn", &tr.cnn}, {"interp", &tr.interp}, {"encoder", &tr.encoder}, {"memory", &tr.memory},
           {"viseme", &tr.viseme}}) {
    Diff d = diff(*got, npy(dir + "/" + stage + ".npy"));
    INFO("stage " << stage << ": max |Δ| " << d.max_abs << " (max |ref| " << d.ref_max << ")");
    CHECK(d.max_abs <= 3e-5 * std::max(1.0, d.ref_max));
  }
  Diff d = diff(verts, npy(dir + "/vertices.npy"));
  INFO("vertices: max |Δ| " << d.max_abs << " m");
  CHECK(d.max_abs <= 2e-5);
  return verts;
}

}  // namespace

TEST_CASE("runner matches PyTorch: constant positional encoding, condition 2, 1 s", "[runner]") { check_case("const_c2_1s"); }
TEST_CASE("runner matches PyTorch: sinusoidal encoding, condition 7, T50 = 205", "[runner]") { check_case("sin_c7_t205"); }
TEST_CASE("runner matches PyTorch: condition 0, short audio", "[runner]") { check_case("const_c0_short"); }
TEST_CASE("runner matches PyTorch: parametrizations.weight.original0/1 names", "[runner]") { check_case("param_names"); }
TEST_CASE("runner matches PyTorch: wider configuration", "[runner]") { check_case("wide"); }
TEST_CASE("runner matches PyTorch: released token 0 (style from step 1), condition 5", "[runner]") {
  check_case("style_token_c5");
}
TEST_CASE("runner matches PyTorch: released token 0 with a single output frame", "[runner]") {
  check_case("style_token_single");
}

TEST_CASE("runner output is bit-identical for 1 and 2 threads", "[runner]") {
  const std::string dir = case_dir("wide");
  ImitatorModel m = ImitatorModel::load(dir + "/model.safetensors");
  std::vector<float> audio = npy(dir + "/audio.npy"), templ = npy(dir + "/template.npy");
  runner::set_runner_threads(1);
  std::vector<float> a = m.predict(audio.data(), audio.size(), templ.data(), 3);
  runner::set_runner_threads(2);
  std::vector<float> b = m.predict(audio.data(), audio.size(), templ.data(), 3);
  runner::set_runner_threads(1);
  CHECK(a == b);
}

TEST_CASE("malformed model files are rejected naming the tensor", "[runner][errors]") {
  auto err = [](const std::string& f) {
    return test::catch_error([&] { ImitatorModel::load(test::fixture("imitator/bad/" + f)); });
  };
  auto e = err("missing.safetensors");
  CHECK(e.kind == "FormatError");
  CHECK_THAT(e.what, Catch::Contains("missing.safetensors") && Catch::Contains("'audio_feature_map.weight' is missing"));
  e = err("shape.safetensors");
  CHECK(e.kind == "FormatError");
  CHECK_THAT(e.what, Catch::Contains("'obj_vector.weight' has wrong shape") && Catch::Contains("got [") &&
                         Catch::Contains("expected ["));
  e = err("unknown.safetensors");
  CHECK_THAT(e.what, Catch::Contains("unknown tensor 'foo.bar'"));
  e = err("noformat.safetensors");
  CHECK_THAT(e.what, Catch::Contains("not a lipbench Imitator model"));
  e = err("badconfig.safetensors");
  CHECK_THAT(e.what, Catch::Contains("config:") && Catch::Contains("num_heads"));
  for (const char* f : {"nan_conv.safetensors", "inf_encoder.safetensors", "nan_motion.safetensors"}) {
    CAPTURE(f);
    e = err(f);
    CHECK(e.kind == "FormatError");
    CHECK_THAT(e.what, Catch::Contains(f) && Catch::Contains("holds NaN or Inf"));
  }
  CHECK_THAT(err("nan_conv.safetensors").what, Catch::Contains("'audio_encoder.feature_extractor.conv_layers.1.conv.weight'"));
  CHECK_THAT(err("inf_encoder.safetensors").what,
             Catch::Contains("'audio_encoder.encoder.layers.1.feed_forward.output_dense.weight'"));
  CHECK_THAT(err("nan_motion.safetensors").what, Catch::Contains("'vertice_map_r.final_out_layer.bias'"));
  CHECK(err("ignored.safetensors").kind == "none");
  CHECK(test::catch_error([] { ImitatorModel::load("/nonexistent/model.safetensors"); }).kind == "InputError");
}

TEST_CASE("too-short audio is an input error, not a crash", "[runner][errors]") {
  ImitatorModel m = ImitatorModel::load(case_dir("const_c2_1s") + "/model.safetensors");
  std::vector<float> tiny(300, 0.1f), templ = npy(case_dir("const_c2_1s") + "/template.npy");
  CHECK(m.output_frames(tiny.size()) == 0);
  auto e = test::catch_error([&] { m.predict(tiny.data(), tiny.size(), templ.data(), 0); });
  CHECK(e.kind == "InputError");
  CHECK_THAT(e.what, Catch::Contains("too short"));
  e = test::catch_error([&] { m.predict(tiny.data(), tiny.size(), templ.data(), 8); });
  CHECK(e.kind == "InputError");
}

TEST_CASE("lipbench run: wav + template → vertices equal PyTorch's", "[runner][cli]") {
  const std::string dir = case_dir("sin_c7_t205");
  test::ScratchDir tmp("run");
  auto r = test::lipbench("run --model " + dir + "/model.safetensors --audio " + dir + "/audio.wav --template " + dir +
                          "/template.npy --condition 7 --threads 2 --quiet --out " + tmp / "p.npy");
  REQUIRE(r.exit_code == 0);
  io::NdArray p = io::read_npy(tmp / "p.npy");
  std::vector<float> want = npy(dir + "/vertices.npy");
  auto meta = test::read_json(dir + "/case.json");
  REQUIRE(p.shape.size() == 2);
  CHECK(p.shape[0] == meta["t30"].get<int64_t>());
  Diff d = diff(p.to_float(), want);
  CHECK(d.max_abs <= 2e-5);
  // Bad inputs: exit 2, one line naming the problem, no output file.
  r = test::lipbench("run --model " + dir + "/model.safetensors --audio " + dir + "/audio.wav --template " + dir +
                     "/template.npy --condition 9 --out " + tmp / "q.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Catch::Contains("--condition"));
  CHECK_FALSE(std::filesystem::exists(tmp / "q.npy"));
  r = test::lipbench("run --model " + dir + "/model.safetensors --audio " + dir + "/template.npy --template " + dir +
                     "/template.npy --out " + tmp / "q.npy");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Catch::Contains("template.npy"));
  CHECK_FALSE(std::filesystem::exists(tmp / "q.npy"));
  r = test::lipbench("run --model " + case_dir("const_c2_1s") + "/template.npy --audio " + dir + "/audio.wav --template " +
                     dir + "/template.npy --out " + tmp / "q.npy");
  CHECK(r.exit_code == 2);
  CHECK_FALSE(std::filesystem::exists(tmp / "q.npy"));
}

TEST_CASE("tools/export_imitator.py converts a Lightning checkpoint the runner then matches", "[runner][export]") {
  const std::string dir = case_dir("ckpt");
  REQUIRE(std::filesystem::exists(dir + "/case.json"));
  test::ScratchDir tmp("export");
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + LIPBENCH_SOURCE_DIR + "/tools/export_imitator.py --ckpt " +
                     dir + "/model.ckpt --config " + dir + "/config.yaml --wav2vec-config " + dir +
                     "/wav2vec_config.json --out " + tmp / "m.safetensors");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  check_case("ckpt", tmp / "m.safetensors");
}

}  // namespace LIPBENCH_UNITY_ID
