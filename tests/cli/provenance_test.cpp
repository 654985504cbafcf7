// Provenance of Imitator predictions (docs/MODEL.md "The official code", docs/CLI.md): the
// exporter's first_token mode, the run record `lipbench run` writes (DIR/run.json, P.npy.run.json)
// and eval reading it back. What eval and report make of a record is tested in-process
// (tests/pipeline/provenance_test.cpp). Expected values are independent of the
// code under test: SHA-256 from Python's hashlib, first_token from the safetensors header parsed
// here, the fixture configs from tools/fixtures/imitator_fixtures.py.
#include <catch2/catch.hpp>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_cache.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;
using test::read_json;
using test::slurp;

namespace {

/// The config JSON of a lipbench model file, read from the safetensors header directly
/// (8-byte little-endian length, then the header JSON whose __metadata__.config is a JSON string).
nlohmann::json model_config(const std::string& path) {
  const std::string b = slurp(path);
  REQUIRE(b.size() >= 8);
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(b[static_cast<size_t>(i)]);
  REQUIRE(b.size() >= 8 + n);
  const auto header = nlohmann::json::parse(b.substr(8, n));
  return nlohmann::json::parse(header.at("__metadata__").at("config").get<std::string>());
}

using test::hashlib_sha256;

std::string case_dir(const std::string& name) {
  const std::string d = test::fixture("imitator/" + name);
  test::require_fixture(d + "/case.json");
  return d;
}

/// A synthetic dataset for the tiny model (V = 1000), its test split predicted by `run --data`: the
/// run shared by the tests (test::tiny_model_run, built once per test run); the predictions are
/// copied, as the tests change their run.json.
struct RunFolder {
  test::ScratchDir dir{"prov-data"};
  std::string data, pred = dir / "pred";
  RunFolder() {
    const std::string shared = test::tiny_model_run();
    data = shared + "/mini";
    fs::copy(shared + "/pred_imitator", pred, fs::copy_options::recursive);
  }
};

}  // namespace

TEST_CASE("export_imitator.py writes first_token style by default, zeros on request, and says which", "[cli][provenance][export][unsanitized]") {
  const std::string dir = case_dir("ckpt");
  test::ScratchDir tmp("prov-export");
  const std::string base = std::string(LIPBENCH_PYTHON) + " " + LIPBENCH_SOURCE_DIR + "/tools/export_imitator.py --ckpt " +
                           dir + "/model.ckpt --config " + dir + "/config.yaml --wav2vec-config " + dir +
                           "/wav2vec_config.json";
  struct Case {
    std::string flags, mode, why;
  };
  for (const Case& c : {Case{"", "style", "predates the style-leak fix f7bfa82"},
                        Case{" --first-token style", "style", "034e07d"},
                        Case{" --first-token zeros", "zeros", "HEAD f7bfa82"},
                        Case{" --set first_token=zeros", "zeros", "HEAD f7bfa82"}}) {
    INFO("flags '" << c.flags << "'");
    const std::string out = tmp / "m.safetensors";
    fs::remove(out);
    auto r = test::run(base + c.flags + " --out " + out);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK(model_config(out).at("first_token") == c.mode);
    // one line naming the mode and the reason
    CHECK_THAT(r.out, Contains("first_token: " + c.mode + " (") && Contains(c.why));
  }
  // --first-token and --set first_token disagreeing: exit 2, one line naming the flag, nothing written
  const std::string bad = tmp / "bad.safetensors";
  auto r = test::run(base + " --first-token style --set first_token=zeros --out " + bad);
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--first-token"));
  CHECK_FALSE(fs::exists(bad));
}

TEST_CASE("run --audio writes P.npy.run.json with the model's SHA-256 and first_token", "[cli][provenance][run]") {
  test::ScratchDir tmp("prov-run");
  // style_token_c5 has first_token "style" in its config, const_c2_1s "zeros" (imitator_fixtures.py)
  for (const std::string name : {"style_token_c5", "const_c2_1s"}) {
    INFO(name);
    const std::string dir = case_dir(name), model = dir + "/model.safetensors", out = tmp / (name + ".npy");
    auto r = test::lipbench("run --model " + model + " --audio " + dir + "/audio.wav --template " + dir +
                            "/template.npy --quiet --out " + out);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    REQUIRE(fs::exists(out));
    const auto rec = read_json(out + ".run.json");
    CHECK(rec.at("format") == "lipbench-run-v1");
    CHECK(rec.at("model").at("sha256") == hashlib_sha256(model));
    CHECK(rec.at("model").at("first_token") == model_config(model).at("first_token"));
    CHECK(rec.at("model").at("first_token") == (name == "const_c2_1s" ? "zeros" : "style"));
    CHECK(rec.at("model").at("first_token_source") == "model config");
    CHECK(rec.at("model").at("path") == model);
    CHECK_THAT(rec.at("lipbench").at("command").get<std::string>(), Contains("run --model " + model));
    CHECK_FALSE(rec.at("lipbench").at("version").get<std::string>().empty());
    CHECK(rec.at("inputs").at("audio") == dir + "/audio.wav");
  }
}

TEST_CASE("run of a model whose config lacks first_token records the loader's default, and eval --json carries the record",
          "[cli][provenance][run][eval]") {
  RunFolder f;
  REQUIRE_FALSE(model_config(test::kTinyModel).contains("first_token"));  // the committed tiny model predates the key
  const auto rec = read_json(f.pred + "/run.json");
  CHECK(rec.at("model").at("first_token") == "zeros");
  CHECK_THAT(rec.at("model").at("first_token_source").get<std::string>(), Contains("default"));
  CHECK(rec.at("model").at("sha256") == hashlib_sha256(test::kTinyModel));
  CHECK(rec.at("inputs").at("split") == "test");
  CHECK(rec.at("inputs").at("sequences") == 6);  // the mini test split

  // What eval makes of the record (also without one, another tool's, a broken one) and what the
  // report shows is tested in-process (tests/pipeline/provenance_test.cpp).
  auto r = test::lipbench("eval --data " + f.data + " --pred " + f.pred + " --split test --quiet --json " + f.dir / "with.json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto with = read_json(f.dir / "with.json");
  REQUIRE(with.contains("prediction_provenance"));
  const auto& pp = with["prediction_provenance"];
  CHECK(pp.at("first_token") == "zeros");
  CHECK(pp.at("model_sha256") == hashlib_sha256(test::kTinyModel));
  CHECK(pp.at("model") == test::kTinyModel);
}

TEST_CASE("a failed run leaves neither the prediction nor its sidecar", "[cli][provenance][run][errors]") {
  const std::string dir = case_dir("const_c2_1s");
  test::ScratchDir tmp("prov-fail");
  // the tiny model predicts 1000 vertices, the fixture's template has 50: refused before writing
  auto r = test::lipbench("run --model " + test::kTinyModel + " --audio " + dir + "/audio.wav --template " + dir +
                          "/template.npy --out " + tmp / "p.npy");
  CHECK(r.exit_code == 2);
  CHECK_FALSE(fs::exists(tmp / "p.npy"));
  CHECK_FALSE(fs::exists(tmp / "p.npy.run.json"));
  CHECK(std::distance(fs::directory_iterator(tmp.path), fs::directory_iterator{}) == 0);
}

}  // namespace LIPBENCH_UNITY_ID
