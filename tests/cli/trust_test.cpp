// The ordinary mistakes of a user (#14), run as the user runs them: predictions in millimetres or
// centimetres, offsets without the template, 60 fps predictions under the default 30, a .h5 store
// recording its own fps, missing and unmatched sequences. Each is refused with a hint, or scored
// and reported; the corrected runs equal the independent numpy reference (tools/metrics_reference.py
// via tools/fixtures/eval_fixtures.py and trust_fixtures.py).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_files.hpp"
#include "test_util.hpp"

using namespace lipbench;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

const std::string kData = test::fixture("dataset/faceformer");
const std::string kTrust = test::fixture("trust");

/// Every summary value of `json_path` equals `expected` (name → value) to `eps` relative.
void check_summary(const std::string& json_path, const nlohmann::json& expected, double eps) {
  const auto j = test::read_json(json_path);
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

}  // namespace

TEST_CASE("trust: millimetres are refused with a hint, and --pred-units mm scores them in metres", "[cli][trust]") {
  test::ScratchDir dir("trust-mm");
  auto r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/mm --json " + (dir / "r.json") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(kTrust + "/mm/") && Contains("looks like millimetres") &&
                        Contains("lipbench expects metres: pass --pred-units mm"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir / "r.json"));  // nothing half-written
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/mm --pred-units mm --json " + (dir / "r.json") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  check_summary(dir / "r.json", test::read_json(test::fixture("eval/expected.json"))["summary"], 1e-5);
  CHECK(test::read_json(dir / "r.json")["pred"]["units"] == "mm");
  // Centimetres get their own hint.
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/cm --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("looks like centimetres") && Contains("pass --pred-units cm"));
  // Metres declared as millimetres do not fit either.
  r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --pred-units mm --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("the ground truth's scale") && Contains("--pred-units"));
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/mm --pred-units km --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--pred-units: expected m, cm or mm"));
}

TEST_CASE("trust: offsets without the template are refused, and --pred-offsets adds it", "[cli][trust]") {
  test::ScratchDir dir("trust-offsets");
  auto r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/offsets --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("looks like offsets from the template") && Contains("pass --pred-offsets"));
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/offsets --pred-offsets --json " + (dir / "r.json") +
                     " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  check_summary(dir / "r.json", test::read_json(test::fixture("eval/expected.json"))["summary"], 1e-5);
  // --no-sanity-checks scores them as given (the confident wrong number of before, now on request).
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/offsets --no-sanity-checks --json " +
                     (dir / "raw.json") + " --quiet");
  REQUIRE(r.exit_code == 0);
  const auto raw = test::read_json(dir / "raw.json");
  CHECK(raw["pred"]["sanity_checks"] == false);
  CHECK(raw["metrics"]["l2_face"]["value"].get<double>() > 50.0);  // ~79 mm: the template's distance
}

TEST_CASE("trust: 60 fps predictions under --pred-fps 30 are refused with 'try --pred-fps 60'", "[cli][trust]") {
  test::ScratchDir dir("trust-fps");
  auto r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/fps60 --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("as many as the ground truth has at 60 fps") && Contains("try --pred-fps 60"));
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/fps60 --pred-fps 60 --json " + (dir / "r.json") +
                     " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto want = test::read_json(kTrust + "/expected.json")["summary"];
  check_summary(dir / "r.json", want, 1e-6);
  // Scored anyway, the dropped-frames warning says which side is longer and by how much.
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/fps60 --no-sanity-checks --json " + (dir / "w.json") +
                     " --quiet");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Contains("the prediction is") && Contains("frames longer after alignment") &&
                        Contains("at 60 fps →") && Contains("pred 31 frames at 30 fps"));
  const auto w = test::read_json(dir / "w.json");
  REQUIRE(w["warnings"].size() >= 1);  // the warnings are in the JSON too
  CHECK_THAT(w["warnings"][0].get<std::string>(), Contains("frames longer after alignment"));
}

TEST_CASE("trust: a .h5 prediction store's per-sequence fps is honoured", "[cli][trust]") {
  test::ScratchDir dir("trust-h5");
  auto r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/fps60.h5 --json " + (dir / "r.json") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  check_summary(dir / "r.json", test::read_json(kTrust + "/expected.json")["summary"], 1e-6);
  const auto j = test::read_json(dir / "r.json");
  CHECK(j["pred"]["fps"] == 60.0);
  REQUIRE(j["sequences"].size() == 4);
  CHECK(j["sequences"][0]["frames_dropped"] == 0);
  // A --pred-fps that contradicts the store is refused.
  r = test::lipbench("eval --data " + kData + " --pred " + kTrust + "/fps60.h5 --pred-fps 30 --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("the store records fps = 60") && Contains("--pred-fps 30"));
}

TEST_CASE("trust: missing and unmatched sequences are in the JSON, and --require-complete refuses them", "[cli][trust]") {
  test::ScratchDir dir("trust-missing");
  const std::string data = data_with_split(dir);
  const auto expected = test::read_json(kTrust + "/expected.json");
  auto r = test::lipbench("eval --data " + data + " --pred " + kTrust + "/incomplete --split test --json " +
                          (dir / "r.json") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = test::read_json(dir / "r.json");
  CHECK(j["missing"] == expected["missing"]);
  CHECK(j["unmatched"].empty());
  CHECK(j["coverage"]["expected"] == 4);
  CHECK(j["coverage"]["scored"] == 3);
  REQUIRE(j["warnings"].size() == 1);
  CHECK_THAT(j["warnings"][0].get<std::string>(), Contains("1 ground-truth sequences of split 'test' have no prediction") &&
                                                      Contains(expected["missing"][0].get<std::string>()));
  CHECK_THAT(r.err, Contains("warning: 1 ground-truth sequences"));

  r = test::lipbench("eval --data " + data + " --pred " + kTrust + "/incomplete --split test --require-complete --json " +
                     (dir / "c.json") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--require-complete: 1 ground-truth sequences of split 'test' have no prediction") &&
                        Contains(expected["missing"][0].get<std::string>()));
  CHECK_FALSE(fs::exists(dir / "c.json"));
  r = test::lipbench("eval --data " + data + " --pred " + kTrust + "/incomplete --require-complete --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--require-complete: needs --split"));

  // A prediction without ground truth is listed, not scored (and refused under --require-complete).
  const fs::path extra = dir.path / "extra";
  fs::copy(test::fixture("eval/pred"), extra, fs::copy_options::recursive);
  fs::copy_file(test::fixture("eval/no_gt/FaceTalk_170728_03272_TA_sentence99.npy"),
                extra / "FaceTalk_170728_03272_TA_sentence99.npy");
  r = test::lipbench("eval --data " + data + " --pred " + extra.string() + " --json " + (dir / "u.json") + " --quiet");
  REQUIRE(r.exit_code == 0);
  j = test::read_json(dir / "u.json");
  CHECK(j["unmatched"] == nlohmann::json::array({"FaceTalk_170728_03272_TA_sentence99"}));
  CHECK(j["sequences"].size() == 4);
  CHECK_THAT(r.err, Contains("1 predictions have no ground truth") && Contains("sentence99"));
  r = test::lipbench("eval --data " + data + " --pred " + extra.string() + " --split test --require-complete --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("have no ground truth: FaceTalk_170728_03272_TA_sentence99"));
}

TEST_CASE("trust: leaderboard takes eval's prediction options and marks methods scored on fewer sequences",
          "[cli][trust][leaderboard]") {
  test::ScratchDir dir("trust-leaderboard");
  const std::string data = data_with_split(dir);
  auto r = test::lipbench("leaderboard --data " + data + " --split test --methods " + test::fixture("eval/pred") + "," +
                          kTrust + "/incomplete," + kTrust + "/fps60 --pred-fps 60 --out " + (dir / "lb") + " --quiet");
  // --pred-fps 60 applies to every given folder: the 30 fps ones are now refused, naming the fix.
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("try --pred-fps 30"));
  r = test::lipbench("leaderboard --data " + data + " --split test --methods " + test::fixture("eval/pred") + "," + kTrust +
                     "/incomplete --out " + (dir / "lb") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.empty());  // --quiet: nothing on stdout
  const std::string md = test::slurp(dir / "lb/leaderboard.md");
  CHECK_THAT(md, Contains("| incomplete † |") && Contains("† scored on a different set of sequences than pred (4 sequences): incomplete 3"));
  const auto lb = test::read_json(dir / "lb/leaderboard.json");
  REQUIRE(lb["methods"].size() == 2);
  CHECK(lb["methods"][0]["same_sequences"] == true);
  CHECK(lb["methods"][1]["same_sequences"] == false);
  CHECK(lb["methods"][1]["missing"] == 1);
  CHECK_THAT(test::slurp(dir / "lb/leaderboard.csv"), Contains(",sequences\n") && Contains(",3\n"));
  CHECK_THAT(r.err, Contains("incomplete: 1 ground-truth sequences of split 'test' have no prediction"));
  // --require-complete refuses the incomplete method.
  r = test::lipbench("leaderboard --data " + data + " --split test --methods " + kTrust + "/incomplete --require-complete --out " +
                     (dir / "lb2") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--require-complete"));
}

TEST_CASE("trust: plot refuses millimetres like eval", "[cli][trust][plot][render]") {
  test::ScratchDir dir("trust-plot");
  auto r = test::lipbench("plot lip-distance --data " + kData + " --pred " + kTrust + "/mm --sequence FaceTalk_170728_03272_TA_sentence22 --out " +
                          (dir / "p.png"));
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("looks like millimetres"));
  CHECK_FALSE(fs::exists(dir / "p.png"));
}

TEST_CASE("trust: --condition all scores every condition, each pair weighing the same", "[cli][trust]") {
  test::ScratchDir dir("trust-conditions");
  const std::string pred = test::fixture("eval/conditions");
  auto r = test::lipbench("eval --data " + kData + " --pred " + pred + " --quiet");
  CHECK(r.exit_code == 2);  // two conditions and no --condition
  CHECK_THAT(r.err, Contains("--condition"));
  r = test::lipbench("eval --data " + kData + " --pred " + pred + " --condition all --json " + (dir / "all.json") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = test::lipbench("eval --data " + kData + " --pred " + pred + " --condition FaceTalk_170904_00128_TA --json " +
                     (dir / "one.json") + " --quiet");
  REQUIRE(r.exit_code == 0);
  const auto all = test::read_json(dir / "all.json"), one = test::read_json(dir / "one.json");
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

TEST_CASE("trust: report gives each method's sequence count and marks methods scored on a different set",
          "[cli][trust][report]") {
  test::ScratchDir dir("trust-report");
  const std::string data = data_with_split(dir);
  auto r = test::lipbench("eval --data " + data + " --pred " + test::fixture("eval/pred") + " --split test --json " +
                          (dir / "full.json") + " --quiet");
  REQUIRE(r.exit_code == 0);
  r = test::lipbench("eval --data " + data + " --pred " + kTrust + "/incomplete --split test --json " + (dir / "part.json") +
                     " --quiet");
  REQUIRE(r.exit_code == 0);
  r = test::lipbench("report --results " + (dir / "full.json") + " " + (dir / "part.json") + " --bootstrap 0 --out " +
                     (dir / "rep"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string md = test::slurp(dir / "rep/report.md");
  CHECK_THAT(md, Contains("`pred` (4 sequences)") && Contains("`incomplete` (3 sequences)"));
  CHECK_THAT(md, Contains("| incomplete † |") &&
                     Contains("† scored on a different set of sequences than pred (4 sequences): incomplete 3"));
  CHECK_THAT(test::slurp(dir / "rep/report.html"), Contains("scored on a different set of sequences"));
}

TEST_CASE("trust: leaderboard takes --condition (one or all) as eval does, scored as the numpy reference",
          "[cli][trust][leaderboard]") {
  test::ScratchDir dir("trust-lb-conditions");
  const std::string data = data_with_split(dir);
  const std::string pred = test::fixture("eval/conditions");
  // Two conditions and no --condition: the error names the flag the leaderboard now takes.
  auto r = test::lipbench("leaderboard --data " + data + " --split test --methods " + pred + " --out " + (dir / "lb0") +
                          " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("choose one with --condition"));
  r = test::lipbench("leaderboard --data " + data + " --split test --methods " + pred + " --condition all --out " +
                     (dir / "all") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = test::lipbench("leaderboard --data " + data + " --split test --methods " + pred +
                     " --condition FaceTalk_170904_00128_TA --out " + (dir / "one") + " --quiet");
  REQUIRE(r.exit_code == 0);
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

TEST_CASE("trust: a duration no frame rate explains is refused, naming --pred-fps and --data-fps", "[cli][trust]") {
  test::ScratchDir dir("trust-duration");
  // The fixture's data are at 60 fps; declared 30, the 30 fps predictions look half as long.
  auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --data-fps 30 --json " +
                          (dir / "r.json") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains(test::fixture("eval/pred") + "/") && Contains("the ground truth lasts") &&
                        Contains("check --pred-fps and --data-fps"));
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK_FALSE(fs::exists(dir / "r.json"));
  r = test::lipbench("leaderboard --data " + kData + " --split test --methods " + test::fixture("eval/pred") +
                     " --data-fps 30 --out " + (dir / "lb") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("check --pred-fps and --data-fps"));
  // The right rates score it.
  r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --data-fps 60 --quiet");
  CHECK(r.exit_code == 0);
}
