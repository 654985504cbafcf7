// The ordinary mistakes of a user (#14) in-process: predictions in millimetres or centimetres,
// offsets without the template, 60 fps predictions under the default 30, a .h5 store recording its
// own fps, missing and unmatched sequences, in evaluate_predictions, the leaderboard, the report and
// the plots. Each is refused with a hint, or scored and reported; the corrected runs equal the
// independent numpy reference (tools/metrics_reference.py via tools/fixtures/eval_fixtures.py and
// trust_fixtures.py). tests/cli/trust_test.cpp keeps what the command line adds (exit 2, one
// line on stderr, nothing written, the warnings printed).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "pipeline/evaluate.hpp"
#include "pipeline/leaderboard.hpp"
#include "pipeline/plot_data.hpp"
#include "pipeline/report.hpp"
#include "pipeline_test_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

const std::string kData = test::fixture("dataset/faceformer");
const std::string kTrust = test::fixture("trust");

/// Every summary value of the result `j` equals `expected` (name → value) to `eps` relative.
void check_summary(const nlohmann::json& j, const nlohmann::json& expected, double eps) {
  REQUIRE(expected.size() == 12);  // every dialect of metrics/registry.cpp
  for (auto& [name, v] : expected.items()) {
    INFO(name);
    REQUIRE(j["metrics"].contains(name));
    CHECK(j["metrics"][name]["value"].get<double>() == Approx(v.get<double>()).epsilon(eps));
  }
}

/// The FaceFormer-layout fixture copied with a splits.json whose "test" split holds all 4 sequences.
std::string data_with_split(const test::ScratchDir& dir) {
  const fs::path d = dir.path / "data";
  fs::copy(kData, d, fs::copy_options::recursive);
  std::ofstream(d / "splits.json")
      << R"({"test": {"subjects": ["FaceTalk_170728_03272_TA", "FaceTalk_170809_00138_TA"]}})";
  return d.string();
}

/// A leaderboard request as `lipbench leaderboard --data <data> --split test --quiet --out <out>` builds it.
pipeline::LeaderboardRequest leaderboard_request(const std::string& data, std::vector<std::string> methods,
                                                 const std::string& out) {
  pipeline::LeaderboardRequest r;
  r.data = data;
  r.split = "test";
  r.methods = std::move(methods);
  r.out = out;
  r.threads = 2;
  r.progress = false;
  r.predictions.progress = false;
  r.command_line = "lipbench leaderboard (in-process test)";
  return r;
}

std::string leaderboard_error(const pipeline::LeaderboardRequest& r) {
  return test::error_of([&] { pipeline::run_leaderboard(r); });
}

}  // namespace

TEST_CASE("trust in-process: millimetres are refused with a hint, and pred_units mm scores them in metres",
          "[pipeline][trust]") {
  auto r = test::eval_request(kData, kTrust + "/mm");
  CHECK_THAT(test::eval_error(r), Contains(kTrust + "/mm/") && Contains("looks like millimetres") &&
                                      Contains("lipbench expects metres: pass pred_units mm"));
  r.pred_units = "mm";
  const auto j = test::eval_result(r);
  check_summary(j, test::read_json(test::fixture("eval/expected.json"))["summary"], 1e-5);
  CHECK(j["pred"]["units"] == "mm");
  // Centimetres get their own hint.
  r = test::eval_request(kData, kTrust + "/cm");
  CHECK_THAT(test::eval_error(r), Contains("looks like centimetres") && Contains("pass pred_units cm"));
  // Metres declared as millimetres do not fit either.
  r = test::eval_request(kData, test::fixture("eval/pred"));
  r.pred_units = "mm";
  CHECK_THAT(test::eval_error(r), Contains("the ground truth's scale") && Contains("pred_units"));
  r = test::eval_request(kData, kTrust + "/mm");
  r.pred_units = "km";
  CHECK_THAT(test::eval_error(r), Contains("pred_units: expected m, cm or mm"));
}

TEST_CASE("trust in-process: offsets without the template are refused, and pred_offsets adds it", "[pipeline][trust]") {
  auto r = test::eval_request(kData, kTrust + "/offsets");
  CHECK_THAT(test::eval_error(r), Contains("looks like offsets from the template") && Contains("pass pred_offsets"));
  r.pred_offsets = true;
  check_summary(test::eval_result(r), test::read_json(test::fixture("eval/expected.json"))["summary"], 1e-5);
  // no_sanity_checks scores them as given (the confident wrong number of before, now on request).
  r.pred_offsets = false;
  r.no_sanity_checks = true;
  const auto raw = test::eval_result(r);
  CHECK(raw["pred"]["sanity_checks"] == false);
  CHECK(raw["metrics"]["l2_face"]["value"].get<double>() > 50.0);  // ~79 mm: the template's distance
}

TEST_CASE("trust in-process: 60 fps predictions at pred_fps 30 are refused with 'try --pred-fps 60'", "[pipeline][trust]") {
  auto r = test::eval_request(kData, kTrust + "/fps60");
  CHECK_THAT(test::eval_error(r), Contains("as many as the ground truth has at 60 fps") && Contains("try pred_fps 60"));
  auto at60 = r;
  test::with_pred_fps(at60, 60);
  check_summary(test::eval_result(at60), test::read_json(kTrust + "/expected.json")["summary"], 1e-6);
  // Scored anyway, the dropped-frames warning says which side is longer and by how much.
  r.no_sanity_checks = true;
  const auto run = pipeline::evaluate_predictions(r);
  REQUIRE(run.warnings.size() >= 1);
  CHECK(test::any_contains(run.warnings, "frames longer after alignment"));
  std::string printed;  // what the CLI prints, one "warning: " line each
  for (const auto& w : run.warnings) printed += w + "\n";
  CHECK_THAT(printed, Contains("the prediction is") && Contains("at 60 fps →") && Contains("pred 31 frames at 30 fps"));
  REQUIRE(run.json["warnings"].size() >= 1);  // the warnings are in the JSON too
  CHECK_THAT(run.json["warnings"][0].get<std::string>(), Contains("frames longer after alignment"));
}

TEST_CASE("trust in-process: a .h5 prediction store's per-sequence fps is honoured", "[pipeline][trust]") {
  auto r = test::eval_request(kData, kTrust + "/fps60.h5");
  const auto j = test::eval_result(r);
  check_summary(j, test::read_json(kTrust + "/expected.json")["summary"], 1e-6);
  CHECK(j["pred"]["fps"] == 60.0);
  REQUIRE(j["sequences"].size() == 4);
  CHECK(j["sequences"][0]["frames_dropped"] == 0);
  // A pred_fps given that contradicts the store is refused.
  test::with_pred_fps(r, 30);
  CHECK_THAT(test::eval_error(r), Contains("the store records fps = 60") && Contains("pred_fps 30"));
}

TEST_CASE("trust in-process: missing and unmatched sequences are in the result, and require_complete refuses them",
          "[pipeline][trust]") {
  test::ScratchDir dir("trust-missing");
  const std::string data = data_with_split(dir);
  const auto expected = test::read_json(kTrust + "/expected.json");
  auto r = test::eval_request(data, kTrust + "/incomplete");
  r.split = "test";
  const auto run = pipeline::evaluate_predictions(r);
  const auto& j = run.json;
  CHECK(j["missing"] == expected["missing"]);
  CHECK(run.missing == expected["missing"].get<std::vector<std::string>>());
  CHECK(j["unmatched"].empty());
  CHECK(j["coverage"]["expected"] == 4);
  CHECK(j["coverage"]["scored"] == 3);
  REQUIRE(j["warnings"].size() == 1);
  CHECK_THAT(j["warnings"][0].get<std::string>(), Contains("1 ground-truth sequences of split 'test' have no prediction") &&
                                                      Contains(expected["missing"][0].get<std::string>()));
  REQUIRE(run.warnings.size() == 1);  // what the CLI prints as "warning: ..."
  CHECK_THAT(run.warnings[0], Contains("1 ground-truth sequences"));

  r.require_complete = true;
  CHECK_THAT(test::eval_error(r), Contains("require_complete: 1 ground-truth sequences of split 'test' have no prediction") &&
                                      Contains(expected["missing"][0].get<std::string>()));
  r.split.clear();
  CHECK_THAT(test::eval_error(r), Contains("require_complete: needs split"));

  // A prediction without ground truth is listed, not scored (and refused with require_complete).
  const fs::path extra = dir.path / "extra";
  fs::copy(test::fixture("eval/pred"), extra, fs::copy_options::recursive);
  fs::copy_file(test::fixture("eval/no_gt/FaceTalk_170728_03272_TA_sentence99.npy"),
                extra / "FaceTalk_170728_03272_TA_sentence99.npy");
  auto u = test::eval_request(data, extra.string());
  const auto urun = pipeline::evaluate_predictions(u);
  CHECK(urun.json["unmatched"] == nlohmann::json::array({"FaceTalk_170728_03272_TA_sentence99"}));
  CHECK(urun.json["sequences"].size() == 4);
  std::string printed;
  for (const auto& w : urun.warnings) printed += w + "\n";
  CHECK_THAT(printed, Contains("1 predictions have no ground truth") && Contains("sentence99"));
  u.split = "test";
  u.require_complete = true;
  CHECK_THAT(test::eval_error(u), Contains("have no ground truth: FaceTalk_170728_03272_TA_sentence99"));
}

TEST_CASE("trust in-process: the leaderboard takes eval's prediction options and marks methods scored on fewer sequences",
          "[pipeline][trust][leaderboard]") {
  test::ScratchDir dir("trust-leaderboard");
  const std::string data = data_with_split(dir);
  auto r = leaderboard_request(data, {test::fixture("eval/pred"), kTrust + "/incomplete", kTrust + "/fps60"}, dir / "lb");
  test::with_pred_fps(r.predictions, 60);
  // pred_fps 60 applies to every given folder: the 30 fps ones are now refused, naming the fix.
  CHECK_THAT(leaderboard_error(r), Contains("try pred_fps 30"));
  r = leaderboard_request(data, {test::fixture("eval/pred"), kTrust + "/incomplete"}, dir / "lb");
  const auto res = pipeline::run_leaderboard(r);
  const std::string md = test::slurp(dir / "lb/leaderboard.md");
  CHECK(md == res.markdown);
  CHECK_THAT(md, Contains("| incomplete † |") &&
                     Contains("† scored on a different set of sequences than pred (4 sequences): incomplete 3"));
  const auto lb = test::read_json(dir / "lb/leaderboard.json");
  REQUIRE(lb["methods"].size() == 2);
  CHECK(lb["methods"][0]["same_sequences"] == true);
  CHECK(lb["methods"][1]["same_sequences"] == false);
  CHECK(lb["methods"][1]["missing"] == 1);
  CHECK_THAT(test::slurp(dir / "lb/leaderboard.csv"), Contains(",sequences\n") && Contains(",3\n"));
  CHECK(test::any_contains(res.warnings, "incomplete: 1 ground-truth sequences of split 'test' have no prediction"));
  // require_complete refuses the incomplete method.
  r = leaderboard_request(data, {kTrust + "/incomplete"}, dir / "lb2");
  r.predictions.require_complete = true;
  CHECK_THAT(leaderboard_error(r), Contains("require_complete"));
}

TEST_CASE("trust in-process: the lip-distance plot refuses millimetres like eval", "[pipeline][trust][plot]") {
  auto r = test::eval_request(kData, "");
  const Dataset d = pipeline::load_for_plot(r);
  CHECK_THAT(test::error_of([&] {
               pipeline::lip_distance_curves(r, d, {kTrust + "/mm"}, {}, "FaceTalk_170728_03272_TA_sentence22", false);
             }),
             Contains("looks like millimetres"));
}

TEST_CASE("trust in-process: condition 'all' scores every condition, each pair weighing the same", "[pipeline][trust]") {
  const std::string pred = test::fixture("eval/conditions");
  auto r = test::eval_request(kData, pred);
  CHECK_THAT(test::eval_error(r), Contains("condition"));  // two conditions and no condition chosen
  r.condition = "all";
  const auto all = test::eval_result(r);
  r.condition = "FaceTalk_170904_00128_TA";
  const auto one = test::eval_result(r);
  // The fixture writes the same array under both conditions: the mean over the two pairs is the
  // value of either one.
  REQUIRE(all["sequences"].size() == 2);
  CHECK(all["sequences"][0]["condition"] == "FaceTalk_170728_03272_TA");
  CHECK(all["sequences"][1]["condition"] == "FaceTalk_170904_00128_TA");
  CHECK(all["pred"]["condition"] == "all");
  CHECK(all["pred"]["conditions"] == nlohmann::json::array({"FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA"}));
  REQUIRE(one["metrics"].size() == 12);
  for (auto& [name, m] : one["metrics"].items()) {
    INFO(name);
    CHECK(all["metrics"][name]["value"].get<double>() == Approx(m["value"].get<double>()).epsilon(1e-12));
  }
}

TEST_CASE("trust in-process: the report gives each method's sequence count and marks methods scored on a different set",
          "[pipeline][trust][report]") {
  test::ScratchDir dir("trust-report");
  const std::string data = data_with_split(dir);
  auto write_result = [&](const std::string& pred, const std::string& name) {
    auto r = test::eval_request(data, pred);
    r.split = "test";
    std::ofstream(dir / name) << test::eval_result(r).dump(2) << "\n";
    return dir / name;
  };
  pipeline::ReportRequest rep;
  rep.results = {write_result(test::fixture("eval/pred"), "full.json"), write_result(kTrust + "/incomplete", "part.json")};
  rep.bootstrap = 0;
  rep.out = dir / "rep";
  const auto folder = pipeline::write_report_folder(rep);
  CHECK(folder.methods == 2);
  const std::string md = test::slurp(dir / "rep/report.md");
  CHECK_THAT(md, Contains("`pred` (4 sequences)") && Contains("`incomplete` (3 sequences)"));
  CHECK_THAT(md, Contains("| incomplete † |") &&
                     Contains("† scored on a different set of sequences than pred (4 sequences): incomplete 3"));
  CHECK_THAT(test::slurp(dir / "rep/report.html"), Contains("scored on a different set of sequences"));
}

TEST_CASE("trust in-process: the leaderboard takes a condition (one or all) as eval does, scored as the numpy reference",
          "[pipeline][trust][leaderboard]") {
  test::ScratchDir dir("trust-lb-conditions");
  const std::string data = data_with_split(dir);
  const std::string pred = test::fixture("eval/conditions");
  // Two conditions and none chosen: the error names the flag the leaderboard takes.
  CHECK_THAT(leaderboard_error(leaderboard_request(data, {pred}, dir / "lb0")), Contains("choose one with condition"));
  auto r = leaderboard_request(data, {pred}, dir / "all");
  r.predictions.condition = "all";
  pipeline::run_leaderboard(r);
  r = leaderboard_request(data, {pred}, dir / "one");
  r.predictions.condition = "FaceTalk_170904_00128_TA";
  pipeline::run_leaderboard(r);
  const auto all = test::read_json(dir / "all/conditions.json"), one = test::read_json(dir / "one/conditions.json");
  CHECK(all["pred"]["condition"] == "all");
  CHECK(one["pred"]["condition"] == "FaceTalk_170904_00128_TA");
  REQUIRE(all["sequences"].size() == 2);  // one sequence under two conditions
  REQUIRE(one["sequences"].size() == 1);
  // The fixture saved the same numpy-scored array under both conditions: each row equals the
  // numpy reference's values for that sequence (tools/fixtures/eval_fixtures.py).
  const std::string id = all["sequences"][0]["id"];
  const auto want = test::read_json(test::fixture("eval/expected.json"))["sequences"][id]["metrics"];
  REQUIRE(want.size() == 12);
  for (auto& [name, v] : want.items()) {
    INFO(name);
    for (const auto* j : {&all["sequences"][0], &all["sequences"][1], &one["sequences"][0]})
      CHECK((*j)["metrics"][name].get<double>() == Approx(v.get<double>()).epsilon(1e-6));
  }
}

TEST_CASE("trust in-process: a duration no frame rate explains is refused, naming --pred-fps and --data-fps",
          "[pipeline][trust]") {
  test::ScratchDir dir("trust-duration");
  // The fixture's data are at 60 fps; declared 30, the 30 fps predictions look half as long.
  auto r = test::eval_request(kData, test::fixture("eval/pred"));
  r.data_fps = 30;
  CHECK_THAT(test::eval_error(r), Contains(test::fixture("eval/pred") + "/") && Contains("the ground truth lasts") &&
                                      Contains("check pred_fps and data_fps"));
  auto lb = leaderboard_request(kData, {test::fixture("eval/pred")}, dir / "lb");
  lb.predictions.data_fps = 30;
  CHECK_THAT(leaderboard_error(lb), Contains("check pred_fps and data_fps"));
  // The right rates score it.
  r.data_fps = 60;
  CHECK(test::eval_result(r)["sequences"].size() == 4);
}

}  // namespace LIPBENCH_UNITY_ID
