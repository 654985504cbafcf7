// The run record in-process (pipeline/run_provenance.hpp): evaluate_predictions carries a
// prediction folder's run.json as "prediction_provenance", ignores another tool's run.json, refuses
// a lipbench record without the model's hash; the report shows each method's first_token and short
// SHA-256 and flags a mix. The records are made with pipeline::run_record for the committed tiny
// model; the SHA-256 expected is Python's hashlib's. tests/cli/provenance_test.cpp keeps what
// `lipbench run` writes and one eval of its folder.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "pipeline/evaluate.hpp"
#include "pipeline/report.hpp"
#include "pipeline/run_provenance.hpp"
#include "pipeline_test_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;
using test::read_json;
using test::slurp;

namespace {

const std::string kData = test::fixture("dataset/faceformer");

/// The fixture's predictions copied into `dir`/pred with the record `run` writes for the tiny model
/// (a folder's run.json).
struct RecordedFolder {
  test::ScratchDir dir{"prov-inproc"};
  std::string pred = dir / "pred";
  RecordedFolder() {
    fs::copy(test::fixture("eval/pred"), pred, fs::copy_options::recursive);
    pipeline::RunRecordRequest q;
    q.model = test::kTinyModel;
    q.first_token = "zeros";
    q.command_line = "lipbench run (in-process test)";
    q.style = "2";
    q.inputs = {{"data", kData}, {"split", "test"}};
    std::ofstream(pipeline::run_record_path(pred, true)) << pipeline::run_record(q).dump(2) << "\n";
  }
};

}  // namespace

TEST_CASE("the result carries the run record as prediction_provenance, and nothing else changes (in-process)",
          "[pipeline][provenance][eval]") {
  RecordedFolder f;
  const auto r = test::eval_request(kData, f.pred);
  auto with = test::eval_result(r);
  REQUIRE(with.contains("prediction_provenance"));
  const auto& pp = with["prediction_provenance"];
  CHECK(pp.at("first_token") == "zeros");
  CHECK(pp.at("model_sha256") == test::hashlib_sha256(test::kTinyModel));
  CHECK(pp.at("model") == test::kTinyModel);

  // Without run.json (other methods' folders): no key, and the rest of the result is the same.
  fs::rename(f.pred + "/run.json", f.dir / "run.json.saved");
  auto without = test::eval_result(r);
  CHECK_FALSE(without.contains("prediction_provenance"));
  with.erase("prediction_provenance");
  CHECK(with.dump() == without.dump());

  // Another tool's run.json is not lipbench's record: ignored, the evaluation goes on.
  std::ofstream(f.pred + "/run.json") << "{\"epochs\": 3}\n";
  CHECK_FALSE(test::eval_result(r).contains("prediction_provenance"));
  // A lipbench record without the model's hash: an error naming the file.
  std::ofstream(f.pred + "/run.json") << "{\"format\": \"lipbench-run-v1\", \"model\": {\"path\": \"m\", \"first_token\": \"style\"}}\n";
  CHECK_THAT(test::eval_error(r), Contains("run.json") && Contains("sha256"));
}

TEST_CASE("the report shows each method's first_token and short SHA-256 and flags a mix (in-process)",
          "[pipeline][provenance][report]") {
  RecordedFolder f;
  const std::string sha = test::hashlib_sha256(test::kTinyModel);
  const auto a = test::eval_result(test::eval_request(kData, f.pred));
  REQUIRE(a.contains("prediction_provenance"));
  std::ofstream(f.dir / "a.json") << a.dump(2);
  // A second method from a style-token model (another hash): edited from the first result.
  auto b = a;
  b["prediction_provenance"]["first_token"] = "style";
  b["prediction_provenance"]["model_sha256"] = std::string(64, 'e');
  std::ofstream(f.dir / "b.json") << b.dump(2);
  std::ofstream(f.dir / "c.json") << a.dump(2);  // same model as a

  auto report = [&](std::vector<std::string> results, const std::string& out, bool latex) {
    pipeline::ReportRequest q;
    q.results = std::move(results);
    q.bootstrap = 0;
    q.latex = latex;
    q.out = f.dir / out;
    return pipeline::write_report_folder(q);
  };
  const auto mix = report({f.dir / "a.json", f.dir / "b.json"}, "mix", true);
  CHECK(test::any_contains(mix.warnings, "these methods come from models with different first_token"));
  const std::string md = slurp(f.dir / "mix/report.md"), html = slurp(f.dir / "mix/report.html"),
                    tex = slurp(f.dir / "mix/report.tex");
  for (const std::string* doc : {&md, &html, &tex}) {
    CHECK_THAT(*doc, Contains("first_token zeros, sha256 " + sha.substr(0, 12) + ";"));
    CHECK_THAT(*doc, Contains("first_token style, sha256 eeeeeeeeeeee."));
    CHECK_THAT(*doc, Contains("different first_token"));
  }
  CHECK_THAT(md, Contains("- **model**: " + test::kTinyModel + " (first_token zeros, sha256 " + sha + ")"));

  // Two methods from one model: the model line, no warning.
  const auto same = report({f.dir / "a.json", f.dir / "c.json"}, "same", false);
  CHECK_FALSE(test::any_contains(same.warnings, "first_token"));
  CHECK_THAT(slurp(f.dir / "same/report.md"), Contains("first_token zeros") && !Contains("different first_token"));

  // A FaceFormer / CodeTalker model (first_token "n/a") beside an Imitator one: listed, no warning.
  auto ff = a;
  ff["prediction_provenance"]["first_token"] = "n/a";
  ff["prediction_provenance"]["model_sha256"] = std::string(64, 'f');
  std::ofstream(f.dir / "ff.json") << ff.dump(2);
  const auto other = report({f.dir / "a.json", f.dir / "ff.json"}, "other", false);
  CHECK_FALSE(test::any_contains(other.warnings, "first_token"));
  CHECK_THAT(slurp(f.dir / "other/report.md"), Contains("first_token n/a, sha256 ffffffffffff") && !Contains("different first_token"));

  // Results without provenance: the report is what it was before (no model lines at all).
  auto plain = a;
  plain.erase("prediction_provenance");
  std::ofstream(f.dir / "p.json") << plain.dump(2);
  report({f.dir / "p.json"}, "plain", false);
  CHECK_THAT(slurp(f.dir / "plain/report.md"), !Contains("first_token") && !Contains("**model**"));
}

}  // namespace LIPBENCH_UNITY_ID
