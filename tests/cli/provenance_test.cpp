// Provenance of Imitator predictions (docs/MODEL.md "The official code", docs/CLI.md): the
// exporter's first_token mode, the run record `lipbench run` writes (DIR/run.json, P.npy.run.json),
// eval's "prediction_provenance" and report's model lines. Expected values are independent of the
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

/// SHA-256 of a file by Python's hashlib (not lipbench's own implementation).
std::string hashlib_sha256(const std::string& path) {
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],'rb')"
                                                    ".read()).hexdigest())\" " + path);
  REQUIRE(r.exit_code == 0);
  std::string h = r.out;
  while (!h.empty() && (h.back() == '\n' || h.back() == '\r')) h.pop_back();
  REQUIRE(h.size() == 64);
  return h;
}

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

TEST_CASE("export_imitator.py writes first_token style by default, zeros on request, and says which", "[cli][provenance][export]") {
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

TEST_CASE("run of a model whose config lacks first_token records the loader's default", "[cli][provenance][run]") {
  RunFolder f;
  REQUIRE_FALSE(model_config(test::kTinyModel).contains("first_token"));  // the committed tiny model predates the key
  const auto rec = read_json(f.pred + "/run.json");
  CHECK(rec.at("model").at("first_token") == "zeros");
  CHECK_THAT(rec.at("model").at("first_token_source").get<std::string>(), Contains("default"));
  CHECK(rec.at("model").at("sha256") == hashlib_sha256(test::kTinyModel));
  CHECK(rec.at("inputs").at("split") == "test");
  CHECK(rec.at("inputs").at("sequences") == 6);  // the mini test split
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

TEST_CASE("eval --json carries the run record as prediction_provenance, and nothing else changes", "[cli][provenance][eval]") {
  RunFolder f;
  auto r = test::lipbench("eval --data " + f.data + " --pred " + f.pred + " --split test --quiet --json " + f.dir / "with.json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto with = read_json(f.dir / "with.json");
  REQUIRE(with.contains("prediction_provenance"));
  const auto& pp = with["prediction_provenance"];
  CHECK(pp.at("first_token") == "zeros");
  CHECK(pp.at("model_sha256") == hashlib_sha256(test::kTinyModel));
  CHECK(pp.at("model") == test::kTinyModel);

  // Without run.json (other methods' folders): no key, and the rest of the result is the same.
  fs::rename(f.pred + "/run.json", f.dir / "run.json.saved");
  r = test::lipbench("eval --data " + f.data + " --pred " + f.pred + " --split test --quiet --json " + f.dir / "without.json");
  REQUIRE(r.exit_code == 0);
  auto without = read_json(f.dir / "without.json");
  CHECK_FALSE(without.contains("prediction_provenance"));
  with.erase("prediction_provenance");
  with["lipbench"].erase("command");
  without["lipbench"].erase("command");
  CHECK(with.dump() == without.dump());

  // Another tool's run.json is not lipbench's record: ignored, the evaluation goes on.
  std::ofstream(f.pred + "/run.json") << "{\"epochs\": 3}\n";
  r = test::lipbench("eval --data " + f.data + " --pred " + f.pred + " --split test --quiet --json " + f.dir / "foreign.json");
  CHECK(r.exit_code == 0);
  CHECK_FALSE(read_json(f.dir / "foreign.json").contains("prediction_provenance"));
  // A lipbench record without the model's hash: an error naming the file.
  std::ofstream(f.pred + "/run.json") << "{\"format\": \"lipbench-run-v1\", \"model\": {\"path\": \"m\", \"first_token\": \"style\"}}\n";
  r = test::lipbench("eval --data " + f.data + " --pred " + f.pred + " --split test --quiet --json " + f.dir / "bad.json");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("run.json") && Contains("sha256"));
}

TEST_CASE("report shows each method's first_token and short SHA-256 and flags a mix", "[cli][provenance][report]") {
  RunFolder f;
  auto r = test::lipbench("eval --data " + f.data + " --pred " + f.pred + " --split test --quiet --json " + f.dir / "a.json");
  REQUIRE(r.exit_code == 0);
  const std::string sha = hashlib_sha256(test::kTinyModel);
  // A second method from a style-token model (another hash): edited from the first result.
  auto b = read_json(f.dir / "a.json");
  b["prediction_provenance"]["first_token"] = "style";
  b["prediction_provenance"]["model_sha256"] = std::string(64, 'e');
  std::ofstream(f.dir / "b.json") << b.dump(2);
  std::ofstream(f.dir / "c.json") << read_json(f.dir / "a.json").dump(2);  // same model as a

  r = test::lipbench("report --results " + f.dir / "a.json" + " " + f.dir / "b.json" + " --bootstrap 0 --latex --out " +
                     f.dir / "mix");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("warning: these methods come from models with different first_token"));
  const std::string md = slurp(f.dir / "mix/report.md"), html = slurp(f.dir / "mix/report.html"),
                    tex = slurp(f.dir / "mix/report.tex");
  for (const std::string* doc : {&md, &html, &tex}) {
    CHECK_THAT(*doc, Contains("first_token zeros, sha256 " + sha.substr(0, 12) + ";"));
    CHECK_THAT(*doc, Contains("first_token style, sha256 eeeeeeeeeeee."));
    CHECK_THAT(*doc, Contains("different first_token"));
  }
  CHECK_THAT(md, Contains("- **model**: " + test::kTinyModel + " (first_token zeros, sha256 " + sha + ")"));

  // Two methods from one model: the model line, no warning.
  r = test::lipbench("report --results " + f.dir / "a.json" + " " + f.dir / "c.json" + " --bootstrap 0 --out " + f.dir / "same");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, !Contains("first_token"));
  CHECK_THAT(slurp(f.dir / "same/report.md"), Contains("first_token zeros") && !Contains("different first_token"));

  // Results without provenance: the report is what it was before (no model lines at all).
  auto plain = read_json(f.dir / "a.json");
  plain.erase("prediction_provenance");
  std::ofstream(f.dir / "p.json") << plain.dump(2);
  r = test::lipbench("report --results " + f.dir / "p.json" + " --bootstrap 0 --out " + f.dir / "plain");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(slurp(f.dir / "plain/report.md"), !Contains("first_token") && !Contains("**model**"));
}
