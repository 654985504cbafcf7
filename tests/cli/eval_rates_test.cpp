// `lipbench eval` with predictions at a rate that is not an integer ratio of the ground truth's
// (30 fps on 25 fps BIWI, tests/rate_fixture.hpp): exit 2 with one line naming the file,
// --pred-resample's values, and the notes on stderr about per-file run records (<file>.run.json);
// then `run --audio` into a folder and eval reading each file's record. What the checks refuse, the
// interpolation (against numpy.interp) and the provenance block are tested in-process in
// tests/pipeline/eval_rates_test.cpp.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "rate_fixture.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;
using test::read_json;

namespace {

/// `lipbench eval` on the fixture's data and predictions with `args`.
test::RunResult eval(const test::RateData& d, const std::string& args) {
  return test::lipbench("eval --data " + d.data + " --pred " + d.pred + " --metrics lve_codetalker,mve --quiet " + args);
}

}  // namespace

TEST_CASE("a 30 fps prediction on 25 fps BIWI exits 2 with one line naming the file, and --pred-resample linear scores it",
          "[cli][eval][fps][errors]") {
  test::RateData d;
  const std::string file = d.pred + "/F2_e37.npy";
  auto r = eval(d, "--pred-fps 30");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(file) && Contains("--pred-resample linear"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  r = eval(d, "--pred-fps 30 --pred-resample cubic");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--pred-resample") && Contains("linear"));
  r = eval(d, "--pred-fps 30 --pred-resample linear --json " + d.dir / "r.json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(read_json(d.dir / "r.json").at("pred").at("resample").at("method") == "linear");
}

namespace {

/// A lipbench run record as `run` writes it (the fields eval reads), written by hand.
void write_record(const std::string& path, const std::string& model, const std::string& sha, const std::string& token,
                  const std::string& style) {
  nlohmann::json j = {{"format", "lipbench-run-v1"},
                      {"model", {{"path", model}, {"sha256", sha}, {"first_token", token}}},
                      {"style", style}};
  std::ofstream(path) << j.dump(2) << "\n";
}

}  // namespace

TEST_CASE("eval prints the notes on per-file run records on stderr (without --quiet)", "[cli][eval][provenance]") {
  test::RateData d;
  const std::string args = "--pred-fps 30 --pred-resample linear --metrics mve --json " + d.dir / "r.json";
  const std::string f2 = d.pred + "/F2_e37.npy", m3 = d.pred + "/M3_e37.npy";
  SECTION("one model per subject (adapted models)") {
    write_record(f2 + ".run.json", "f2.safetensors", std::string(64, 'a'), "style", "0");
    write_record(m3 + ".run.json", "m3.safetensors", std::string(64, 'b'), "style", "0");
    auto r = test::lipbench("eval --data " + d.data + " --pred " + d.pred + " " + args);
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    CHECK_THAT(r.err, Contains("come from 2 model files"));
  }
  SECTION("only one file has a record") {
    write_record(f2 + ".run.json", "m.safetensors", std::string(64, 'a'), "zeros", "0");
    auto r = test::lipbench("eval --data " + d.data + " --pred " + d.pred + " " + args);
    REQUIRE(r.exit_code == 0);
    CHECK_THAT(r.err, Contains("1 of the 2 predictions") && Contains("no run record"));
  }
}

TEST_CASE("run --audio into a folder, one file per sequence, then eval: each file's own record is read",
          "[cli][eval][provenance][run]") {
  test::ScratchDir dir("eval-perfile");
  const std::string tiny = std::string(LIPBENCH_SOURCE_DIR) + "/tools/models/imitator_tiny.safetensors";
  const std::string raw = dir / "mini", data = dir / "data", pred = dir / "pred", whole = dir / "whole";
  REQUIRE(test::lipbench("synth --preset mini --out " + raw).exit_code == 0);
  REQUIRE(test::lipbench("preprocess vocaset --raw " + raw + " --out " + data).exit_code == 0);
  fs::create_directories(pred);
  const std::vector<std::string> ids = {"SynthTalk_000006_TA_sentence21", "SynthTalk_000006_TA_sentence22"};
  for (const std::string& id : ids) {
    auto r = test::lipbench("run --model " + tiny + " --audio " + data + "/wav/" + id + ".wav --template " + data +
                            "/templates.pkl --subject SynthTalk_000006_TA --condition SynthTalk_000003_TA --quiet --out " +
                            pred + "/" + id + ".npy");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
  }
  // The same predictions as the dataset mode, which takes the template and audio from the data.
  REQUIRE(test::lipbench("run --model " + tiny + " --data " + data + " --split test --condition 2 --quiet --out " + whole)
              .exit_code == 0);
  for (const std::string& id : ids) CHECK(test::slurp(pred + "/" + id + ".npy") == test::slurp(whole + "/" + id + ".npy"));

  auto r = test::lipbench("eval --data " + data + " --pred " + pred + " --metrics lip_max --quiet --json " + dir / "r.json");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto pp = read_json(dir / "r.json").at("prediction_provenance");
  REQUIRE(pp.at("per_file").size() == 2);
  for (size_t i = 0; i < ids.size(); ++i) {
    const std::string side = pred + "/" + ids[i] + ".npy.run.json";
    const auto rec = read_json(side);
    const auto& e = pp.at("per_file")[i];
    CHECK(e.at("file") == ids[i] + ".npy");
    CHECK(e.at("record") == side);
    CHECK(e.at("model_sha256") == rec.at("model").at("sha256"));
    CHECK(e.at("style") == "2");
  }
  CHECK(pp.at("model") == tiny);
  CHECK(pp.at("models") == 1);
}

}  // namespace LIPBENCH_UNITY_ID
