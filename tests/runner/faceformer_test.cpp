// The FaceFormer family (runner/faceformer.hpp) against FaceFormer's OFFICIAL code as written
// (EvelynFan/FaceFormer @ dfaea81, run by tools/fixtures/faceformer_official.py with torchaudio's
// wav2vec 2.0 behind a stub of `transformers`): the committed fixtures in tests/fixtures/faceformer/
// hold the official state_dicts (.pth, read with io::TorchCheckpoint), audio and the official
// predict() outputs; malformed variants are written at test time as safetensors
// (tools/fixtures/faceformer_pth_fixtures.py).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "io/audio.hpp"
#include "io/npy.hpp"
#include "io/safetensors.hpp"
#include "io/torch_checkpoint.hpp"
#include "runner/faceformer.hpp"
#include "runner/imitator.hpp"  // set_runner_threads
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

const std::string kSrc = std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/faceformer/";

/// The committed official checkpoint `name`.pth, read directly.
runner::TensorTable checkpoint(const std::string& name) {
  const std::string path = kSrc + name + ".pth";
  io::TorchCheckpoint ck = io::TorchCheckpoint::open(path);
  runner::TensorTable t;
  t.tensors = ck.tensors();
  t.owner = ck.owner();
  t.path = path;
  return t;
}

/// A generated variant (safetensors) of the vocaset checkpoint.
runner::TensorTable table(const std::string& name) {
  if (name == "vocaset" || name == "biwi") return checkpoint(name);
  const std::string path = test::fixture("faceformer/" + name + ".safetensors");
  test::require_fixture(path);
  auto st = std::make_shared<io::SafeTensors>(io::SafeTensors::open(path));
  runner::TensorTable t;
  t.tensors = st->tensors();
  t.metadata = st->metadata();
  t.owner = st;
  t.path = path;
  return t;
}

std::vector<float> npy(const std::string& path) { return io::read_npy(path).to_float(); }

std::vector<float> audio_of(const std::vector<std::string>& parts) {
  std::vector<float> a;
  for (const std::string& p : parts) {
    io::Audio x = io::read_audio(kSrc + "audio_" + p + ".wav");
    REQUIRE(x.sample_rate == 16000);
    a.insert(a.end(), x.samples.begin(), x.samples.end());
  }
  return a;
}

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

nlohmann::json cases() {
  std::ifstream f(kSrc + "cases.json");
  REQUIRE(f.good());
  return nlohmann::json::parse(f);
}

}  // namespace

TEST_CASE("faceformer: predict equals the official code's predict() for both set-ups and every length", "[faceformer]") {
  const nlohmann::json all = cases();
  REQUIRE(all["official_commit"].get<std::string>().rfind("dfaea81", 0) == 0);
  std::map<std::string, std::unique_ptr<runner::Model>> models;
  for (const char* d : {"vocaset", "biwi"}) models[d] = runner::load_faceformer(table(d), {});
  int checked = 0;
  bool odd = false, even = false, long_voca = false, long_biwi = false;
  for (const auto& c : all["cases"]) {
    const std::string d = c["dataset"];
    const runner::Model& m = *models.at(d);
    const std::vector<float> audio = audio_of(c["audio"].get<std::vector<std::string>>());
    REQUIRE(audio.size() == c["samples"].get<size_t>());
    const std::vector<float> tmpl = npy(kSrc + "template_" + d + ".npy");
    const std::vector<float> want = npy(kSrc + c["file"].get<std::string>());
    const int frames = c["frames"];
    CHECK(m.output_frames(audio.size()) == frames);
    const std::vector<float> got = m.predict(audio.data(), audio.size(), tmpl.data(), c["condition"]);
    REQUIRE(got.size() == static_cast<size_t>(frames) * static_cast<size_t>(m.vertice_dim()));
    const double diff = max_abs_diff(got, want);
    WARN(c["file"].get<std::string>() << ": " << frames << " frames, T50 " << c["t50"] << ", max |lipbench - official| = "
                                       << diff << " m");
    CHECK(diff <= 2e-7);
    ++checked;
    const int t50 = c["t50"];
    if (d == "biwi") (t50 % 2 ? odd : even) = true;
    if (frames > 600) (d == "biwi" ? long_biwi : long_voca) = true;
    if (c.value("max_seq_len_patched", false)) CHECK(c.contains("official_as_written_fails"));
  }
  CHECK(checked == 8);
  CHECK(odd);
  CHECK(even);
  CHECK(long_voca);
  CHECK(long_biwi);
}

TEST_CASE("faceformer: the parity tolerance tells exact GELU from tanh GELU", "[faceformer]") {
  // The same official model with every GELU replaced by the tanh approximation: lipbench (exact
  // GELU) must be farther than the 2e-7 m tolerance from it and within it from the exact output.
  const nlohmann::json all = cases();
  auto m = runner::load_faceformer(table("vocaset"), {});
  const std::vector<float> audio = audio_of({"8s"});
  const std::vector<float> tmpl = npy(kSrc + "template_vocaset.npy");
  const std::vector<float> got = m->predict(audio.data(), audio.size(), tmpl.data(), 3);
  const double exact = max_abs_diff(got, npy(kSrc + all["tanh_gelu"]["like"].get<std::string>()));
  const double tanh = max_abs_diff(got, npy(kSrc + all["tanh_gelu"]["file"].get<std::string>()));
  WARN("exact GELU reference " << exact << " m, tanh GELU reference " << tanh << " m");
  CHECK(exact <= 2e-7);
  CHECK(tanh > 2e-7);
  CHECK(tanh > 10 * exact);
}

TEST_CASE("faceformer: sizes and set-up are recognised from the tensors", "[faceformer]") {
  auto v = runner::load_faceformer(table("vocaset"), {});
  CHECK(v->arch() == "faceformer");
  CHECK(v->dataset() == "vocaset");
  CHECK(v->fps() == 30.0);
  CHECK(v->vertice_dim() == 60);
  CHECK(v->num_conditions() == 8);
  REQUIRE(v->train_subjects().size() == 8);
  CHECK(v->train_subjects()[0] == "FaceTalk_170728_03272_TA");  // main.py's --train_subjects order
  auto b = runner::load_faceformer(table("biwi"), {});
  CHECK(b->dataset() == "biwi");
  CHECK(b->fps() == 25.0);
  CHECK(b->vertice_dim() == 69);
  CHECK(b->num_conditions() == 6);
  CHECK(b->train_subjects() == std::vector<std::string>{"F2", "F3", "F4", "M3", "M4", "M5"});
  // Frame rules: vocaset int(T50/50·30); BIWI floor(T50/2) after the even cut. 16000 samples: T50 49.
  CHECK(v->output_frames(16000) == 29);
  CHECK(b->output_frames(16000) == 24);
  CHECK(v->output_frames(399) == 0);  // shorter than the first convolution's receptive field: T50 0
  CHECK(b->output_frames(720) == 1);  // T50 2
  CHECK(b->output_frames(400) == 0);  // T50 1: cut to 0

  // The expected table is the file's (bar the ignored masked_spec_embed), with the same shapes.
  const runner::TensorTable t = table("vocaset");
  const auto want = runner::faceformer_expected_tensors(t, "");
  size_t listed = 0;
  for (const auto& [name, view] : t.tensors) {
    if (name == "audio_encoder.masked_spec_embed") continue;
    REQUIRE(want.count(name));
    CHECK(want.at(name) == view.shape);
    ++listed;
  }
  CHECK(listed == want.size());
  CHECK(want.at("PPE.pe") == std::vector<int64_t>{1, 630, 64});
  CHECK(runner::faceformer_expected_tensors(table("biwi"), "").at("PPE.pe") == std::vector<int64_t>{1, 625, 128});
  // Forcing the other set-up names PPE.pe's period mismatch.
  runner::LoadOptions o;
  o.dataset = "biwi";
  CHECK_THROWS_WITH(runner::load_faceformer(t, o),
                    Catch::Contains("'PPE.pe' has wrong shape: got [1, 630, 64], expected [1, 625, 64]"));
  o.dataset = "multiface";
  CHECK_THROWS_WITH(runner::load_faceformer(t, o), Catch::Contains("dataset 'multiface' is not vocaset or biwi"));
  // masked_spec_embed is optional.
  CHECK_NOTHROW(runner::load_faceformer(table("no_masked_spec"), {}));
}

TEST_CASE("faceformer: bad checkpoints and inputs are refused naming what is wrong", "[faceformer]") {
  CHECK_THROWS_WITH(runner::load_faceformer(table("bad_missing"), {}),
                    Catch::Contains("tensor 'transformer_decoder.layers.0.norm2.bias' is missing (expected shape [64])"));
  CHECK_THROWS_WITH(runner::load_faceformer(table("bad_shape"), {}),
                    Catch::Contains("'transformer_decoder.layers.0.linear1.weight' has wrong shape: got [127, 64], expected [128, 64]"));
  CHECK_THROWS_WITH(runner::load_faceformer(table("bad_unknown"), {}), Catch::Contains("unknown tensor 'foo.bar' [3]"));
  CHECK_THROWS_AS(runner::load_faceformer(table("bad_nan"), {}), FormatError);
  CHECK_THROWS_WITH(runner::load_faceformer(table("bad_nan"), {}),
                    Catch::Contains("tensor 'transformer_decoder.layers.0.linear1.weight' holds NaN or Inf"));
  auto m = runner::load_faceformer(table("vocaset"), {});
  const std::vector<float> tmpl = npy(kSrc + "template_vocaset.npy");
  const std::vector<float> audio = audio_of({"1s"});
  CHECK_THROWS_WITH(m->predict(audio.data(), audio.size(), tmpl.data(), 8), Catch::Contains("condition 8 is outside"));
  CHECK_THROWS_WITH(m->predict(audio.data(), audio.size(), tmpl.data(), -1), Catch::Contains("condition -1 is outside"));
  CHECK_THROWS_WITH(m->predict(audio.data(), 500, tmpl.data(), 0), Catch::Contains("too short"));
}

TEST_CASE("faceformer: the output is bit-identical for 1 and 2 threads", "[faceformer]") {
  for (const char* d : {"vocaset", "biwi"}) {
    auto m = runner::load_faceformer(table(d), {});
    const std::vector<float> audio = audio_of({"8s"});
    const std::vector<float> tmpl = npy(kSrc + std::string("template_") + d + ".npy");
    runner::set_runner_threads(1);
    const std::vector<float> one = m->predict(audio.data(), audio.size(), tmpl.data(), 1);
    runner::set_runner_threads(2);
    const std::vector<float> two = m->predict(audio.data(), audio.size(), tmpl.data(), 1);
    CHECK(one == two);
  }
}

TEST_CASE("faceformer: the whole-process program of the bench predicts from a .pth", "[faceformer]") {
  // tests/runner/faceformer_predict.cpp, built next to lipbench (bench/faceformer_bench.sh runs it).
  const std::string bin = std::filesystem::path(LIPBENCH_BIN).parent_path() / "faceformer_predict";
  test::ScratchDir dir("faceformer-predict");
  const std::string out = dir / "p.npy";
  auto r = test::run(bin + " " + kSrc + "biwi.pth " + kSrc + "audio_8s.wav " + kSrc + "template_biwi.npy 2 " + out + " 2");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const io::NdArray got = io::read_npy(out);
  CHECK(got.shape == std::vector<int64_t>{200, 69});
  CHECK(max_abs_diff(got.to_float(), npy(kSrc + "biwi_8s_c2.npy")) <= 2e-7);
  r = test::run(bin + " " + kSrc + "biwi.pth " + kSrc + "audio_8s.wav " + kSrc + "template_vocaset.npy 2 " + out);
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("template_vocaset.npy: template has 60 values, the model 69") != std::string::npos);
}

TEST_CASE("faceformer: an unrecognisable set-up gives the vocaset table to compare, and loading asks for the dataset", "[faceformer]") {
  runner::TensorTable t = table("vocaset");
  // Without PPE.pe and with a feature_dim of neither set-up, the set-up cannot be told.
  runner::TensorTable u;
  u.path = "odd.pth";
  for (const auto& [name, view] : t.tensors)
    if (name == "audio_feature_map.weight") {
      io::TensorView v = view;
      v.shape = {32, 128};
      u.tensors[name] = v;
    }
  const auto want = runner::faceformer_expected_tensors(u, "");
  CHECK(want.at("PPE.pe") == std::vector<int64_t>{1, 630, 32});  // vocaset's period, the file's width
  CHECK_THROWS_WITH(runner::load_faceformer(u, {}), Catch::Contains("odd.pth: cannot tell whether this FaceFormer checkpoint is for vocaset or BIWI"));
}

}  // namespace LIPBENCH_UNITY_ID
