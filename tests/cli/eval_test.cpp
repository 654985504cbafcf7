// `lipbench eval` run as a user runs it: the files it writes (--json, --csv, --markdown), its flags,
// exit 2 with one line on stderr and nothing written, --help. Expected values come from the
// independent numpy reference (tools/metrics_reference.py via tools/fixtures/eval_fixtures.py).
// The evaluation itself (every metric per sequence, thread counts, options, every bad input, NaN
// however it is checked) is tested in-process in tests/pipeline/eval_reference_test.cpp.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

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

using test::count_lines;
}  // namespace

TEST_CASE("eval matches the numpy reference for every metric, per sequence and aggregated", "[cli][eval]") {
  test::ScratchDir dir("eval");
  auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --json " + (dir / "r.json") +
                          " --csv " + (dir / "r.csv") + " --markdown " + (dir / "r.md") + " --quiet");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto exp = read_json(test::fixture("eval/expected.json"));
  auto j = read_json(dir / "r.json");
  // The loops below check what expected.json lists, so first require that it lists everything:
  // the 11 metrics of tools/metrics_reference.py (METRICS) and the dataset fixture's 2 subjects ×
  // 2 sentences (tools/fixtures/dataset_fixtures.py). An empty file would otherwise pass.
  REQUIRE(exp["summary"].size() == 12);
  REQUIRE(exp["sequences"].size() == 4);
  for (auto& [name, v] : exp["summary"].items()) {
    INFO(name);
    REQUIRE(j["metrics"].contains(name));
    CHECK(j["metrics"][name]["value"].get<double>() == Approx(v.get<double>()).epsilon(1e-6));
  }
  REQUIRE(j["sequences"].size() == exp["sequences"].size());
  for (const auto& s : j["sequences"]) {
    const auto& e = exp["sequences"][s["id"].get<std::string>()];
    CHECK(s["frames"] == e["frames"]);
    CHECK(s["frames_dropped"] == e["frames_dropped"]);
    REQUIRE(e["metrics"].size() == 12);
    for (auto& [name, v] : e["metrics"].items()) {
      INFO(s["id"] << " " << name);
      CHECK(s["metrics"][name].get<double>() == Approx(v.get<double>()).epsilon(1e-6));
    }
  }
  // provenance: units, dialects, aggregation, regions with size, de-duplication and hash
  CHECK(j["metrics"]["lip_max"]["unit"] == "mm");
  CHECK(j["metrics"]["lip_max"]["dialect"] == "imitator");
  CHECK(j["metrics"]["lve_codetalker"]["unit"] == "m^2");
  CHECK(j["metrics"]["lve_codetalker"]["aggregation"] == "pooled_frames");
  CHECK(j["metrics"]["lip_max"]["aggregation"] == "mean_over_sequences");
  CHECK(j["metrics"]["lip_max"]["region"]["size"] == exp["lips"]["size"]);
  CHECK(j["metrics"]["lip_max"]["region"]["deduplicated_from"] == exp["lips"]["deduplicated_from"]);
  CHECK(j["metrics"]["lip_max"]["region"]["sha256"] == exp["lips"]["sha256"]);
  CHECK(j["metrics"]["fdd_codetalker"]["region"]["sha256"] == exp["upper_face"]["sha256"]);
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["upper"] == 4);
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["lower"] == 6);
  CHECK(j["data"]["layout"] == "faceformer");
  CHECK(j["data"]["fps"] == 60.0);
  CHECK(j["pred"]["fps"] == 30.0);
  CHECK(j["lipbench"]["command"].get<std::string>().find("eval") != std::string::npos);
  // CSV: header + one row per sequence + summary; Markdown: units in the header
  std::string csv = slurp(dir / "r.csv");
  CHECK(count_lines(csv) == 1 + exp["sequences"].size() + 1);
  CHECK(csv.rfind("id,subject,frames,frames_dropped,lip_sync,", 0) == 0);
  CHECK(csv.find("\nsummary,") != std::string::npos);
  std::string md = slurp(dir / "r.md");
  CHECK_THAT(md, Contains("lip_max (mm) ↓") && Contains("lve_codetalker (m^2) ↓") && Contains("| pred |"));
  CHECK(r.out.empty());  // --quiet: the summary table is not printed
}

TEST_CASE("eval options: --metrics, --split and --lip-pair reach the evaluation", "[cli][eval]") {
  test::ScratchDir dir("eval-opts");
  auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") +
                          " --metrics lip_max,lip_sync --split test --lip-pair 3,5 --quiet --json " + (dir / "r.json"));
  REQUIRE(r.exit_code == 0);
  auto j = read_json(dir / "r.json");
  CHECK(j["metrics"].size() == 2);
  // the fixture's test subject is FaceTalk_170809_00138_TA (VOCASET's standard split)
  CHECK(j["sequences"].size() == 2);
  for (const auto& s : j["sequences"]) CHECK(s["subject"] == "FaceTalk_170809_00138_TA");
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["source"] == "--lip-pair");
}

TEST_CASE("eval: bad input exits 2 with one line naming the file and leaves no output", "[cli][eval]") {
  struct Case {
    std::string args, must_contain;
  };
  const std::string e = test::fixture("eval/");
  // One of each kind of error (malformed data, a missing path, a hostile pickle, a bad flag value, a
  // refused prediction); every case is checked in-process (tests/pipeline/eval_reference_test.cpp).
  std::vector<Case> cases = {
      {"--pred " + e + "nan", "NaN/Inf in vertex data at frame 3"},
      {"--pred " + e + "truncated", "FaceTalk_170728_03272_TA_sentence22.npy"},
      {"--pred " + e + "does_not_exist", "does_not_exist"},
      {"--pred " + e + "pred --regions " + e + "hostile.pkl", "os.system"},
      {"--pred " + e + "pred --metrics lip_maxx", "lip_maxx"},
      {"--pred " + e + "pred --pred-fps 25", "try --pred-fps 30"},
  };
  for (const auto& c : cases) {
    test::ScratchDir dir("eval-bad");
    auto r = test::lipbench("eval --data " + kData + " --quiet --json " + (dir / "r.json") + " " + c.args);
    INFO(c.args << "\nstderr: " << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.must_contain));
    CHECK(count_lines(r.err) == 1);
    CHECK(std::distance(fs::directory_iterator(dir.path), fs::directory_iterator{}) == 0);
  }
  CHECK_FALSE(fs::exists(e + "pwned"));
}

TEST_CASE("eval: --landmarks, --mesh and --landmark-ids reach the lip-distance source", "[cli][eval]") {
  test::ScratchDir dir("eval-lmk");
  auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --landmarks " +
                          test::fixture("eval/static_embedding.pkl") + " --mesh " +
                          test::fixture("dataset/external/actor_a/template.obj") +
                          " --landmark-ids 45,49 --metrics lip_sync --quiet --json " + (dir / "r.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = read_json(dir / "r.json");
  auto exp = read_json(test::fixture("eval/expected.json"));
  CHECK(j["metrics"]["lip_sync"]["value"].get<double>() == Approx(exp["lip_sync_landmarks"].get<double>()).epsilon(1e-6));
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["kind"] == "barycentric_landmarks");
}

TEST_CASE("eval --help shows the layouts' prediction rates and splits, and the preset flags", "[cli][eval]") {
  auto r = test::lipbench("eval --help");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("30 (VOCASET), 25 (BIWI)"));  // --pred-fps' default per layout
  CHECK_THAT(r.out, Contains("25 on BIWI"));
  CHECK_THAT(r.out, Contains("train|val|test (VOCASET, Multiface, ScanTalk), train|val|test-a|test-b (BIWI)"));
  CHECK_THAT(r.out, Contains("test-unseen (Multiface)"));
  CHECK_THAT(r.out, Contains("--protocol-force"));
  CHECK_THAT(r.out, Contains("--region"));
}

}  // namespace LIPBENCH_UNITY_ID
