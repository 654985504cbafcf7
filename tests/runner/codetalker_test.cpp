// The CodeTalker family against Doubiiu/CodeTalker's official code run as written (fixtures by
// tools/fixtures/codetalker_official.py, committed under tests/fixtures/codetalker/): random
// weights in the official state_dict format, the official predict() outputs.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "io/audio.hpp"
#include "io/npy.hpp"
#include "io/torch_checkpoint.hpp"
#include "runner/codetalker.hpp"
#include "test_errors.hpp"
#include "test_files.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

std::string dir() { return std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/codetalker/"; }

/// The checkpoint as torch.save wrote it ({'state_dict': ...}), read by io::TorchCheckpoint.
runner::TensorTable table(const std::string& path) {
  const io::TorchCheckpoint ck = io::TorchCheckpoint::open(path);
  REQUIRE(ck.state_dict_key() == "state_dict");
  runner::TensorTable t;
  t.tensors = ck.tensors();
  t.owner = ck.owner();
  t.path = path;
  return t;
}

std::vector<float> samples(const std::string& part) {
  // "1s", "8s" or "8s:N" (the first N samples of the 8 s clip), as the fixture script joins them.
  const size_t colon = part.find(':');
  io::Audio a = io::read_audio(dir() + "audio_" + part.substr(0, colon) + ".wav");
  std::vector<float> x = a.samples;
  if (colon != std::string::npos) x.resize(std::stoul(part.substr(colon + 1)));
  return x;
}

std::unique_ptr<runner::Model> load(const std::string& setup, runner::LoadOptions o = {}) {
  return runner::load_codetalker(table(dir() + setup + "_stage2.pth.tar"), table(dir() + setup + "_stage1.pth.tar"), o);
}

}  // namespace

TEST_CASE("codetalker: lipbench equals the official predict() on every fixture case", "[codetalker][unsanitized]") {
  const auto meta = test::read_json(dir() + "cases.json");
  std::map<std::string, std::unique_ptr<runner::Model>> models;
  std::printf("codetalker parity (max |lipbench - official|, m):\n");
  for (const auto& c : meta["cases"]) {
    const std::string setup = c["dataset"].get<std::string>();
    INFO("case " << c["file"].get<std::string>());
    if (!models.count(setup)) models[setup] = load(setup);
    const runner::Model& m = *models[setup];
    std::vector<float> audio;
    for (const auto& p : c["parts"]) {
      std::vector<float> s = samples(p.get<std::string>());
      audio.insert(audio.end(), s.begin(), s.end());
    }
    REQUIRE(audio.size() == c["samples"].get<size_t>());
    const std::vector<float> templ = io::read_npy(dir() + "template_" + setup + ".npy").to_float();
    const std::vector<float> want = io::read_npy(dir() + c["file"].get<std::string>()).to_float();
    const int T = c["frames"].get<int>();
    CHECK(m.output_frames(audio.size()) == T);
    const std::vector<float> got = m.predict(audio.data(), audio.size(), templ.data(), c["condition"].get<int>());
    REQUIRE(got.size() == want.size());
    double worst = 0;
    for (size_t i = 0; i < got.size(); ++i) worst = std::max(worst, std::abs(double(got[i]) - want[i]));
    std::printf("  %-28s %4d frames  %.2e%s\n", c["file"].get<std::string>().c_str(), T, worst,
                c["patched_past_600"].get<bool>() ? "  (official with max_seq_len raised)" : "");
    CHECK(worst <= 2e-7);
  }
}

TEST_CASE("codetalker: sizes and set-up come from the two files", "[codetalker]") {
  auto v = load("vocaset");
  CHECK(v->arch() == "codetalker");
  CHECK(v->dataset() == "vocaset");
  CHECK(v->fps() == 30.0);
  CHECK(v->vertice_dim() == 30);
  CHECK(v->num_conditions() == 8);
  CHECK(v->files() == std::vector<std::string>{dir() + "vocaset_stage2.pth.tar", dir() + "vocaset_stage1.pth.tar"});
  auto b = load("biwi");
  CHECK(b->dataset() == "biwi");
  CHECK(b->fps() == 25.0);
  CHECK(b->vertice_dim() == 27);
  CHECK(b->num_conditions() == 6);
  // BIWI: T50 cut to even, two features per frame. 16000 samples → T50 = 49 → 24 frames.
  CHECK(b->output_frames(16000) == 24);
  CHECK(b->output_frames(16320) == 25);
  // vocaset: int(T50 / 50 · 30).
  CHECK(v->output_frames(16000) == 29);
  // Too short for two frames: 0 (the official VQ decoder fails on one frame).
  CHECK(v->output_frames(1000) == 0);
  CHECK(b->output_frames(1000) == 0);
  auto t = runner::codetalker_expected_tensors(table(dir() + "biwi_stage2.pth.tar"), "biwi");
  CHECK(t.at("transformer_decoder.layers.11.linear1.weight") == std::vector<int64_t>{64, 32});
  CHECK(t.count("transformer_decoder.layers.12.linear1.weight") == 0);
  CHECK(t.at("feat_map.weight") == std::vector<int64_t>{24, 32});
  auto q = runner::codetalker_vqvae_expected_tensors(table(dir() + "biwi_stage1.pth.tar"));
  CHECK(q.at("decoder.decoder_linear_embedding_pre.net.weight") == std::vector<int64_t>{16, 24});
  CHECK(q.count("decoder.vertice_map_reverse.bias") == 0);
}

TEST_CASE("codetalker: bad inputs are refused naming the file and the tensor", "[codetalker]") {
  const runner::TensorTable s2 = table(dir() + "biwi_stage2.pth.tar"), s1 = table(dir() + "biwi_stage1.pth.tar");
  SECTION("the other set-up's VQ-VAE") {
    auto e = test::catch_error([&] { runner::load_codetalker(s2, table(dir() + "vocaset_stage1.pth.tar"), {}); });
    CHECK(e.kind == "FormatError");
    CHECK_THAT(e.what, Catch::Contains("vocaset_stage1.pth.tar") && Catch::Contains("vertice_dim 27"));
  }
  SECTION("a stage-1 file given as the model") {
    auto e = test::catch_error([&] { runner::load_codetalker(s1, s1, {}); });
    CHECK(e.kind == "FormatError");
    CHECK_THAT(e.what, Catch::Contains("'audio_feature_map.weight' is missing"));
  }
  SECTION("a missing, a mis-shaped and an unknown tensor") {
    runner::TensorTable t = s2;
    t.tensors.erase("transformer_decoder.layers.3.norm2.bias");
    auto e = test::catch_error([&] { runner::load_codetalker(t, s1, {}); });
    CHECK_THAT(e.what, Catch::Contains("tensor 'transformer_decoder.layers.3.norm2.bias' is missing (expected shape [32])"));
    t = s2;
    t.tensors.at("vertice_map.bias").shape = {31};
    e = test::catch_error([&] { runner::load_codetalker(t, s1, {}); });
    CHECK_THAT(e.what, Catch::Contains("tensor 'vertice_map.bias' has wrong shape: got [31], expected [32]"));
    t = s2;
    t.tensors["autoencoder.quantize.embedding.weight"] = s1.tensors.at("quantize.embedding.weight");
    e = test::catch_error([&] { runner::load_codetalker(t, s1, {}); });
    CHECK_THAT(e.what, Catch::Contains("unknown tensor 'autoencoder.quantize.embedding.weight'"));
  }
  SECTION("NaN weights") {
    runner::TensorTable t = s1;
    io::TensorView& v = t.tensors.at("quantize.embedding.weight");
    REQUIRE(v.dtype == "F32");
    std::vector<float> codes(static_cast<size_t>(v.numel()), 0.5f);
    codes[5] = std::nanf("");
    v.data = reinterpret_cast<const uint8_t*>(codes.data());
    auto e = test::catch_error([&] { runner::load_codetalker(s2, t, {}); });
    CHECK(e.kind == "FormatError");
    CHECK_THAT(e.what, Catch::Contains("biwi_stage1.pth.tar") && Catch::Contains("'quantize.embedding.weight' holds NaN"));
  }
  SECTION("a condition outside the training subjects, audio too short") {
    auto m = runner::load_codetalker(s2, s1, {});
    std::vector<float> audio(16000, 0.1f), templ(27, 0.0f);
    for (size_t i = 0; i < audio.size(); ++i) audio[i] = std::sin(0.01f * static_cast<float>(i));
    auto e = test::catch_error([&] { m->predict(audio.data(), audio.size(), templ.data(), 6); });
    CHECK(e.kind == "InputError");
    CHECK_THAT(e.what, Catch::Contains("condition 6 is outside [0, 6)"));
    e = test::catch_error([&] { m->predict(audio.data(), 1000, templ.data(), 0); });
    CHECK(e.kind == "InputError");
    CHECK_THAT(e.what, Catch::Contains("too short"));
  }
  SECTION("a dataset that is neither") {
    runner::LoadOptions o;
    o.dataset = "multiface";
    auto e = test::catch_error([&] { runner::load_codetalker(s2, s1, o); });
    CHECK(e.kind == "InputError");
    CHECK_THAT(e.what, Catch::Contains("'multiface' is not one of vocaset, biwi"));
  }
}

TEST_CASE("codetalker: the VQ-VAE is found beside the model as the releases ship it", "[codetalker]") {
  namespace fs = std::filesystem;
  const fs::path root = fs::temp_directory_path() / "lipbench_codetalker_find";
  fs::remove_all(root);
  fs::create_directories(root / "BIWI");
  fs::create_directories(root / "RUN/vocaset/CodeTalker_s2/model");
  fs::create_directories(root / "RUN/vocaset/CodeTalker_s1/model");
  for (const fs::path& p : {root / "BIWI/biwi_stage2.pth.tar", root / "BIWI/biwi_stage1.pth.tar",
                            root / "RUN/vocaset/CodeTalker_s2/model/model.pth.tar",
                            root / "RUN/vocaset/CodeTalker_s1/model/model.pth.tar"})
    std::ofstream(p) << "x";
  CHECK(runner::find_codetalker_vqvae((root / "BIWI/biwi_stage2.pth.tar").string()) ==
        (root / "BIWI/biwi_stage1.pth.tar").string());
  CHECK(runner::find_codetalker_vqvae((root / "RUN/vocaset/CodeTalker_s2/model/model.pth.tar").string()) ==
        (root / "RUN/vocaset/CodeTalker_s1/model/model.pth.tar").string());
  fs::remove(root / "BIWI/biwi_stage1.pth.tar");
  auto e = test::catch_error([&] { runner::find_codetalker_vqvae((root / "BIWI/biwi_stage2.pth.tar").string()); });
  CHECK(e.kind == "InputError");
  CHECK_THAT(e.what, Catch::Contains("vqvae") && Catch::Contains("biwi_stage1.pth.tar"));
  fs::remove_all(root);
}

TEST_CASE("codetalker: the tolerance tells the VQ decoder's tanh GELU from the exact one", "[codetalker]") {
  // vocaset_1s_c0_exact_gelu.npy: the official model with its MLPs' tanh GELU replaced by the exact
  // GELU (the only change); lipbench must be near the official output and far from this one.
  auto m = load("vocaset");
  const std::vector<float> audio = samples("1s");
  const std::vector<float> templ = io::read_npy(dir() + "template_vocaset.npy").to_float();
  const std::vector<float> got = m->predict(audio.data(), audio.size(), templ.data(), 0);
  const std::vector<float> exact = io::read_npy(dir() + "vocaset_1s_c0_exact_gelu.npy").to_float();
  const std::vector<float> official = io::read_npy(dir() + "vocaset_1s_c0.npy").to_float();
  REQUIRE(got.size() == exact.size());
  double to_exact = 0, to_official = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    to_exact = std::max(to_exact, std::abs(double(got[i]) - exact[i]));
    to_official = std::max(to_official, std::abs(double(got[i]) - official[i]));
  }
  INFO("max |lipbench - exact-GELU official| " << to_exact << ", to the official " << to_official);
  CHECK(to_official <= 2e-7);
  CHECK(to_exact > 4 * 2e-7);  // measured 1.2e-6: 5.8× the tolerance, 78× lipbench's distance to the official
}

}  // namespace LIPBENCH_UNITY_ID
