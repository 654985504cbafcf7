// evaluate_predictions in-process with predictions at a rate that is not an integer ratio of the
// ground truth's (30 fps on 25 fps BIWI): the errors name the prediction file and give the whole
// hint, and pred_resample "linear" interpolates (checked against numpy.interp, tests/rate_fixture.hpp,
// and recorded as pred.resample). Also: per-file run records (<file>.run.json) in a prediction
// folder, written here by hand. tests/cli/eval_rates_test.cpp keeps the exit code, the one line
// and the notes on stderr.
#include <catch2/catch.hpp>
#include <fstream>
#include <nlohmann/json.hpp>

#include "pipeline/evaluate.hpp"
#include "pipeline_test_util.hpp"
#include "rate_fixture.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
using test::read_json;

namespace {

/// `eval --data <BIWI> --pred <pred30> --metrics lve_codetalker,mve --quiet`.
pipeline::EvalRequest rate_request(const test::RateData& d) {
  auto r = test::eval_request(d.data, d.pred);
  r.metrics = "lve_codetalker,mve";
  return r;
}

/// A lipbench run record as `run` writes it (the fields eval reads), written by hand.
void write_record(const std::string& path, const std::string& model, const std::string& sha, const std::string& token,
                  const std::string& style) {
  nlohmann::json j = {{"format", "lipbench-run-v1"},
                      {"model", {{"path", model}, {"sha256", sha}, {"first_token", token}}},
                      {"style", style}};
  std::ofstream(path) << j.dump(2) << "\n";
}

}  // namespace

TEST_CASE("a 30 fps prediction on 25 fps BIWI: the first hint is the whole fix, and every error names the file (in-process)",
          "[pipeline][eval][fps][errors]") {
  test::RateData d;
  const std::string file = d.pred + "/F2_e37.npy";
  // BIWI's default prediction rate is 25; the frame count fits 30 fps, which 25 fps cannot stride.
  auto r = rate_request(d);
  CHECK_THAT(test::eval_error(r), Contains(file) && Contains("try pred_fps 30 pred_resample linear"));
  // pred_fps 30 alone: the rates are not in an integer ratio; the message names the file.
  test::with_pred_fps(r, 30);
  CHECK_THAT(test::eval_error(r), Contains(file) && Contains("30 fps") && Contains("25 fps") && Contains("pred_resample linear"));
  // Without sanity checks too: the alignment refuses, naming the file.
  auto unchecked = r;
  unchecked.no_sanity_checks = true;
  CHECK_THAT(test::eval_error(unchecked), Contains(file) && Contains("not in an integer ratio"));
  auto zero = rate_request(d);
  test::with_pred_fps(zero, 0);
  CHECK_THAT(test::eval_error(zero), Contains(d.pred + "/") && Contains("not a positive number"));
  auto cubic = r;
  cubic.pred_resample = "cubic";
  CHECK_THAT(test::eval_error(cubic), Contains("pred_resample") && Contains("linear"));
}

TEST_CASE("pred_resample linear interpolates to the ground truth's rate as numpy.interp does, and says so (in-process)",
          "[pipeline][eval][fps][resample]") {
  test::RateData d;
  auto r = rate_request(d);
  test::with_pred_fps(r, 30);
  r.pred_resample = "linear";
  const auto want = read_json(d.dir / "expected.json");
  const auto got = test::eval_result(r);
  const double lve = got.at("metrics").at("lve_codetalker").at("value").get<double>();
  const double mve = got.at("metrics").at("mve").at("value").get<double>();
  CHECK(lve == Approx(want.at("lve_codetalker").get<double>()).epsilon(1e-5));
  CHECK(mve == Approx(want.at("mve").get<double>()).epsilon(1e-5));
  REQUIRE(got.at("sequences").size() == 2);
  for (const auto& s : got.at("sequences")) CHECK(s.at("frames") == want.at("frames").at(s.at("id").get<std::string>()));
  const auto& rs = got.at("pred").at("resample");
  CHECK(rs.at("method") == "linear");
  CHECK(rs.at("from_fps") == 30.0);
  CHECK(rs.at("to_fps") == 25.0);
  CHECK(got.at("pred").at("fps") == 30.0);  // the files' rate; the interpolation is in pred.resample
  CHECK_THAT(got.at("metrics").at("mve").at("alignment").get<std::string>(),
             Contains("pred interpolated linearly from 30 to 25 fps"));

  // Rates in an integer ratio are strided as before: pred_resample changes nothing there.
  auto strided = test::eval_request(d.data, d.pred);
  strided.data_fps = 60;
  test::with_pred_fps(strided, 30);
  strided.no_sanity_checks = true;
  strided.metrics = "mve";
  auto a = test::eval_result(strided);
  strided.pred_resample = "linear";
  auto b = test::eval_result(strided);
  CHECK_FALSE(b.at("pred").contains("resample"));
  CHECK(a.dump() == b.dump());
}

TEST_CASE("evaluate_predictions honours per-file run records in a prediction folder and lists them per file (in-process)",
          "[pipeline][eval][provenance]") {
  test::RateData d;
  auto r = rate_request(d);
  test::with_pred_fps(r, 30);
  r.pred_resample = "linear";
  const std::string f2 = d.pred + "/F2_e37.npy", m3 = d.pred + "/M3_e37.npy";
  const std::string sha_a(64, 'a'), sha_b(64, 'b');

  SECTION("one model for every file: its hash at the top, each file's record and style listed") {
    write_record(f2 + ".run.json", "m.safetensors", sha_a, "zeros", "0");
    write_record(m3 + ".run.json", "m.safetensors", sha_a, "zeros", "1");
    const auto pp = test::eval_result(r).at("prediction_provenance");
    CHECK(pp.at("model_sha256") == sha_a);
    CHECK(pp.at("first_token") == "zeros");
    CHECK(pp.at("model") == "m.safetensors");
    CHECK(pp.at("models") == 1);
    CHECK(pp.at("without_record") == 0);
    REQUIRE(pp.at("per_file").size() == 2);
    CHECK(pp.at("per_file")[0].at("file") == "F2_e37.npy");
    CHECK(pp.at("per_file")[0].at("record") == f2 + ".run.json");
    CHECK(pp.at("per_file")[0].at("style") == "0");
    CHECK(pp.at("per_file")[1].at("style") == "1");
  }
  SECTION("one model per subject (adapted models): listed, a note, no refusal") {
    write_record(f2 + ".run.json", "f2.safetensors", sha_a, "style", "0");
    write_record(m3 + ".run.json", "m3.safetensors", sha_b, "style", "0");
    r.metrics = "mve";
    const auto run = pipeline::evaluate_predictions(r);
    CHECK(test::any_contains(run.notes, "come from 2 model files"));
    const auto& pp = run.json.at("prediction_provenance");
    CHECK(pp.at("models") == 2);
    CHECK(pp.at("model_sha256") == "several");
    CHECK(pp.at("first_token") == "style");
    CHECK(pp.at("per_file")[1].at("model_sha256") == sha_b);
    CHECK(run.json.at("warnings").empty());
    CHECK(run.warnings.empty());
  }
  SECTION("models with different first_token: a warning in the result") {
    write_record(f2 + ".run.json", "f2.safetensors", sha_a, "style", "0");
    write_record(m3 + ".run.json", "m3.safetensors", sha_b, "zeros", "0");
    const auto j = test::eval_result(r);
    CHECK(j.at("prediction_provenance").at("first_token") == "several");
    REQUIRE(j.at("warnings").size() == 1);
    CHECK_THAT(j.at("warnings")[0].get<std::string>(), Contains("first_token") && Contains("1 with style, 1 with zeros"));
  }
  SECTION("a file without its own record takes the folder's run.json") {
    write_record(d.pred + "/run.json", "folder.safetensors", sha_b, "zeros", "2");
    write_record(m3 + ".run.json", "m.safetensors", sha_a, "zeros", "1");
    const auto pp = test::eval_result(r).at("prediction_provenance");
    CHECK(pp.at("per_file")[0].at("record") == d.pred + "/run.json");
    CHECK(pp.at("per_file")[0].at("model_sha256") == sha_b);
    CHECK(pp.at("per_file")[1].at("model_sha256") == sha_a);
    CHECK(pp.at("models") == 2);
  }
  SECTION("only one file has a record: the other is listed without one, and a note says so") {
    write_record(f2 + ".run.json", "m.safetensors", sha_a, "zeros", "0");
    r.metrics = "mve";
    const auto run = pipeline::evaluate_predictions(r);
    std::string notes;  // what the CLI prints on stderr: the notes, then the warnings
    for (const auto& n : run.notes) notes += n + "\n";
    for (const auto& w : run.warnings) notes += w + "\n";
    CHECK_THAT(notes, Contains("1 of the 2 predictions") && Contains("no run record"));
    const auto& pp = run.json.at("prediction_provenance");
    CHECK(pp.at("without_record") == 1);
    CHECK(pp.at("per_file")[1].at("record").is_null());
  }
  SECTION("only the folder's run.json: the block is what it was (no per_file)") {
    write_record(d.pred + "/run.json", "folder.safetensors", sha_b, "zeros", "2");
    const auto pp = test::eval_result(r).at("prediction_provenance");
    CHECK(pp == nlohmann::json({{"first_token", "zeros"}, {"model_sha256", sha_b}, {"model", "folder.safetensors"},
                                {"record", d.pred + "/run.json"}}));
  }
}

}  // namespace LIPBENCH_UNITY_ID
