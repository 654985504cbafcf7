// End-to-end tests of `lipbench eval`, run as a user runs it. Expected values come from the
// independent numpy reference (tools/metrics_reference.py via tools/fixtures/eval_fixtures.py).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_files.hpp"
#include "test_util.hpp"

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

TEST_CASE("eval is bit-identical for any thread count", "[cli][eval]") {
  test::ScratchDir dir("eval-threads");
  for (int t : {1, 2, 3}) {
    auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --quiet --threads " +
                            std::to_string(t) + " --json " + (dir / ("t" + std::to_string(t) + ".json")));
    REQUIRE(r.exit_code == 0);
  }
  auto a = read_json(dir / "t1.json"), b = read_json(dir / "t2.json"), c = read_json(dir / "t3.json");
  CHECK(a["metrics"].dump() == b["metrics"].dump());
  CHECK(a["sequences"].dump() == b["sequences"].dump());
  CHECK(a["sequences"].dump() == c["sequences"].dump());
}

TEST_CASE("eval options: metric subset, split, lip pair, regions file", "[cli][eval]") {
  test::ScratchDir dir("eval-opts");
  auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") +
                          " --metrics lip_max,l2_face --split test --lip-pair 3,5 --quiet --json " + (dir / "r.json"));
  REQUIRE(r.exit_code == 0);
  auto j = read_json(dir / "r.json");
  CHECK(j["metrics"].size() == 2);
  // the fixture's test subject is FaceTalk_170809_00138_TA (VOCASET's standard split)
  CHECK(j["sequences"].size() == 2);
  for (const auto& s : j["sequences"]) CHECK(s["subject"] == "FaceTalk_170809_00138_TA");
  auto exp = read_json(test::fixture("eval/expected.json"));
  for (const auto& s : j["sequences"])
    CHECK(s["metrics"]["lip_max"].get<double>() ==
          Approx(exp["sequences"][s["id"].get<std::string>()]["metrics"]["lip_max"].get<double>()).epsilon(1e-6));
  // explicit lip pair changes lip_sync's provenance
  auto r2 = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") +
                           " --metrics lip_sync --lip-pair 3,5 --quiet --json " + (dir / "r2.json"));
  REQUIRE(r2.exit_code == 0);
  CHECK(read_json(dir / "r2.json")["metrics"]["lip_sync"]["lip_distance"]["source"] == "--lip-pair");
}

TEST_CASE("eval: bad input exits 2 with one line naming the file and leaves no output", "[cli][eval]") {
  struct Case {
    std::string args, must_contain;
  };
  const std::string e = test::fixture("eval/");
  std::vector<Case> cases = {
      {"--pred " + e + "nan", "NaN/Inf in vertex data at frame 3"},
      {"--pred " + e + "inf", "frame 5"},
      {"--pred " + e + "wrong_v", "FaceTalk_170728_03272_TA_sentence22.npy"},
      {"--pred " + e + "no_gt", "sentence99"},
      {"--pred " + e + "truncated", "FaceTalk_170728_03272_TA_sentence22.npy"},
      {"--pred " + e + "lying", "FaceTalk_170728_03272_TA_sentence22.npy"},
      {"--pred " + e + "garbage", "FaceTalk_170728_03272_TA_sentence22.npy"},
      {"--pred " + e + "empty", "no predictions"},
      {"--pred " + e + "conditions", "--condition"},
      {"--pred " + e + "does_not_exist", "does_not_exist"},
      {"--pred " + e + "pred --regions " + e + "regions_out_of_range.json", "index 20"},
      {"--pred " + e + "pred --regions " + e + "hostile.pkl", "os.system"},
      {"--pred " + e + "pred --regions " + e + "truncated.pkl", "truncated.pkl"},
      {"--pred " + e + "pred --metrics lip_maxx", "lip_maxx"},
      {"--pred " + e + "pred --lip-pair 3", "--lip-pair"},
      {"--pred " + e + "pred --lip-pair 3,500", "500"},
      // 25 fps cannot be aligned with 60 fps ground truth; the frame count fits 30 fps.
      {"--pred " + e + "pred --pred-fps 25", "try --pred-fps 30"},
      {"--pred " + e + "pred --pred-fps 25 --no-sanity-checks", "integer ratio"},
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

// The scorer proves most frames finite as it scores them and the others are scanned
// (metrics/scoring_engine.cpp, stream_frames): whichever way a frame is checked, the error is the
// one a check-everything-first pass gives. Expected frames are where the fixture put the NaN.
TEST_CASE("eval: NaN/Inf is found however the frame is checked, and reported in file order", "[cli][eval]") {
  const std::string e = test::fixture("eval/");
  const std::string id = "FaceTalk_170728_03272_TA_sentence22.npy";
  struct Case {
    std::string args, file, frame;
  };
  const std::vector<Case> cases = {
      // vertex 0 is not a lip vertex: LVE alone never reads it, the scan finds it
      {"--data " + kData + " --pred " + e + "nan_outside_lips --metrics lve_codetalker", "eval/nan_outside_lips/" + id, "frame 4"},
      {"--data " + kData + " --pred " + e + "nan_outside_lips", "eval/nan_outside_lips/" + id, "frame 4"},
      // ground truth: frame 6 is compared (gt[::2] against prediction frame 3), frame 3 is not
      {"--data " + e + "data_nan_gt --pred " + e + "pred", "data_nan_gt/vertices_npy/" + id, "frame 6"},
      {"--data " + e + "data_nan_gt --pred " + e + "pred --metrics lve_codetalker", "data_nan_gt/vertices_npy/" + id, "frame 6"},
      // a bad prediction frame (5) is reported before the bad ground-truth frame (6, aligned with 3)
      {"--data " + e + "data_nan_gt --pred " + e + "nan_late", "eval/nan_late/" + id, "frame 5"},
      {"--data " + e + "data_nan_gt --pred " + e + "nan_late --threads 1", "eval/nan_late/" + id, "frame 5"},
  };
  REQUIRE(cases.size() == 6);
  for (const auto& c : cases) {
    test::ScratchDir dir("eval-nan");
    auto r = test::lipbench("eval " + c.args + " --quiet --json " + (dir / "r.json"));
    INFO(c.args << "\nstderr: " << r.err);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains(c.file) && Contains("NaN/Inf in vertex data at " + c.frame));
    CHECK(count_lines(r.err) == 1);
    CHECK_FALSE(fs::exists(dir / "r.json"));
  }
  // the same data without the NaN scores (the checks do not refuse good frames)
  test::ScratchDir dir("eval-nan-ok");
  auto ok = test::lipbench("eval --data " + kData + " --pred " + e + "pred --metrics lve_codetalker --quiet --json " + (dir / "r.json"));
  INFO(ok.err);
  CHECK(ok.exit_code == 0);
}

TEST_CASE("eval: lip distance from barycentric landmarks 45/49 of a static embedding", "[cli][eval]") {
  test::ScratchDir dir("eval-lmk");
  auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --landmarks " +
                          test::fixture("eval/static_embedding.pkl") + " --mesh " +
                          test::fixture("dataset/external/actor_a/template.obj") +
                          " --metrics lip_sync --quiet --json " + (dir / "r.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = read_json(dir / "r.json");
  auto exp = read_json(test::fixture("eval/expected.json"));
  CHECK(j["metrics"]["lip_sync"]["value"].get<double>() == Approx(exp["lip_sync_landmarks"].get<double>()).epsilon(1e-6));
  CHECK(j["metrics"]["lip_sync"]["lip_distance"]["kind"] == "barycentric_landmarks");
  // a landmark number past int32 is refused (not wrapped around onto landmark 45)
  auto big = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --landmarks " +
                            test::fixture("eval/static_embedding.pkl") + " --mesh " +
                            test::fixture("dataset/external/actor_a/template.obj") +
                            " --metrics lip_sync --landmark-ids 4294967341,49 --quiet");
  CHECK(big.exit_code == 2);
  CHECK_THAT(big.err, Contains("static_embedding.pkl") && Contains("lip landmark 4294967341 is outside [0, 51)"));
  // without faces the landmarks cannot be placed
  auto r2 = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/pred") + " --landmarks " +
                           test::fixture("eval/static_embedding.pkl") + " --metrics lip_sync --quiet");
  CHECK(r2.exit_code == 2);
  CHECK_THAT(r2.err, Contains("--mesh"));
}

TEST_CASE("eval: a condition is chosen with --condition", "[cli][eval]") {
  test::ScratchDir dir("eval-cond");
  auto r = test::lipbench("eval --data " + kData + " --pred " + test::fixture("eval/conditions") +
                          " --condition FaceTalk_170904_00128_TA --quiet --json " + (dir / "r.json"));
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  auto j = read_json(dir / "r.json");
  CHECK(j["pred"]["condition"] == "FaceTalk_170904_00128_TA");
  CHECK(j["sequences"].size() == 1);
}

TEST_CASE("eval: a missing regions file asks for --regions", "[cli][eval]") {
  test::ScratchDir dir("eval-noreg");
  fs::copy(kData, dir / "data", fs::copy_options::recursive);
  fs::remove(dir / "data/regions.json");
  auto r = test::lipbench("eval --data " + (dir / "data") + " --pred " + test::fixture("eval/pred") + " --quiet");
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.err, Contains("--regions"));
  // metrics that need no region still run
  auto r2 = test::lipbench("eval --data " + (dir / "data") + " --pred " + test::fixture("eval/pred") +
                           " --metrics l2_face,mve --quiet");
  CHECK(r2.exit_code == 0);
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
