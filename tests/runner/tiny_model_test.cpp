// The committed small trained model (tools/models/imitator_tiny.safetensors, trained by
// tools/train_tiny_imitator.py on the synthetic mini train split): dataset mode of `lipbench run`,
// its test-split predictions beat the `static` baseline under `lipbench eval`, determinism.
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "test_cache.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

const std::string kModel = std::string(LIPBENCH_SOURCE_DIR) + "/tools/models/imitator_tiny.safetensors";

/// The mini dataset, the tiny model's and the static baseline's test-split predictions and their eval
/// results: built once per test run (test::tiny_model_run), read-only; what a test writes goes to
/// its own `dir`.
struct TinyRun {
  test::ScratchDir dir{"tiny-model"};
  std::string shared, data;
  nlohmann::json imitator, stat;
  TinyRun() {
    shared = test::tiny_model_run();
    data = shared + "/mini";
    imitator = test::read_json(shared + "/imitator.json");
    stat = test::read_json(shared + "/static.json");
  }
  std::string pred_imitator() const { return shared + "/pred_imitator"; }
  static double value(const nlohmann::json& j, const std::string& m) { return j.at("metrics").at(m).at("value").get<double>(); }
};

TinyRun& tiny() {
  static TinyRun run;
  return run;
}

}  // namespace

TEST_CASE("the trained tiny Imitator beats static on lip_max and lip_sync (mini test split)", "[runner][model]") {
  TinyRun& r = tiny();
  for (const std::string m : {"lip_sync", "lip_max", "l2_lip", "l2_face"})
    WARN(m << ": imitator-tiny " << TinyRun::value(r.imitator, m) << " mm, static " << TinyRun::value(r.stat, m) << " mm");
  CHECK(TinyRun::value(r.imitator, "lip_max") < TinyRun::value(r.stat, "lip_max"));
  CHECK(TinyRun::value(r.imitator, "lip_sync") < TinyRun::value(r.stat, "lip_sync"));
  CHECK(r.imitator.at("sequences").size() == r.stat.at("sequences").size());
}

TEST_CASE("run --data writes one file per sequence, identical for 1 and 2 threads", "[runner][model]") {
  TinyRun& r = tiny();
  auto one = test::lipbench("run --model " + kModel + " --data " + r.data + " --split test --threads 1 --quiet --out " +
                            r.dir / "pred_t1");
  REQUIRE(one.exit_code == 0);
  size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(r.pred_imitator())) {
    // run.json, the run's provenance record, names its own command line (threads, output folder);
    // its content is tested in tests/cli/provenance_test.cpp.
    if (e.path().filename() == "run.json") continue;
    ++n;
    const std::string other = r.dir / ("pred_t1/" + e.path().filename().string());
    REQUIRE(std::filesystem::exists(other));
    CHECK(test::slurp(e.path().string()) == test::slurp(other));
  }
  REQUIRE(n > 0);  // the comparison above ran at least once
  CHECK(n == r.imitator.at("sequences").size());
  // An existing non-empty folder is not overwritten without --force; nothing else is touched.
  auto again = test::lipbench("run --model " + kModel + " --data " + r.data + " --split test --quiet --out " +
                              r.dir / "pred_t1");
  CHECK(again.exit_code == 2);
  CHECK_THAT(again.err, Catch::Contains("--force"));
}

TEST_CASE("run --data with a model for another mesh fails before writing anything", "[runner][model][errors]") {
  TinyRun& r = tiny();
  auto e = test::lipbench("run --model " + test::fixture("imitator/const_c2_1s/model.safetensors") + " --data " + r.data +
                          " --quiet --out " + r.dir / "pred_wrong");
  CHECK(e.exit_code == 2);
  CHECK_THAT(e.err, Catch::Contains("vertices but the model predicts"));
  CHECK_FALSE(std::filesystem::exists(r.dir / "pred_wrong"));
  e = test::lipbench("run --model " + kModel + " --data " + r.data + " --split nosuchsplit --quiet --out " +
                     r.dir / "pred_wrong");
  CHECK(e.exit_code == 2);
  CHECK_FALSE(std::filesystem::exists(r.dir / "pred_wrong"));
}

TEST_CASE("ablate stages: Table 2 rows equal the per-variant eval results, figure and logs written", "[runner][ablate][render]") {
  TinyRun& r = tiny();
  const std::string out = r.dir / "ablate_stages";
  auto e = test::lipbench("ablate stages --model " + kModel + " --data " + r.data +
                          " --subject SynthTalk_000006_TA --refs 2 --epochs 20,10 --basis-lr 1e-5 --quiet --out " + out);
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  nlohmann::json t = test::read_json(out + "/table2.json");
  REQUIRE(t.at("rows").size() == 3);
  const char* keys[] = {"stage_initial", "stage_style", "stage_basis"};
  const char* stages[] = {"initial", "style", "basis"};
  for (size_t i = 0; i < 3; ++i) {
    nlohmann::json res = test::read_json(out + "/results/" + keys[i] + ".json");
    CHECK(res.at("ablation").at("stage") == stages[i]);
    CHECK(t["rows"][i]["ablation"]["stage"] == stages[i]);
    for (const std::string m : {"lip_sync", "lip_max", "l2_lip_imitator", "l2_face"})
      CHECK(t["rows"][i]["values"][m].get<double>() == res.at("metrics").at(m).at("value").get<double>());
    // Every prediction file the result names exists where the output folder put it (not in the
    // temporary folder it was scored in).
    REQUIRE(res.at("sequences").size() > 0);
    for (const auto& q : res["sequences"]) CHECK(std::filesystem::exists(q.at("pred_file").get<std::string>()));
    CHECK(res.at("pred").at("abs_path") == (std::filesystem::current_path() / out / "pred" / keys[i]).lexically_normal().string());
  }
  // The initial style is the unadapted model: its predictions equal `lipbench run`'s for condition 2.
  size_t initial_files = 0;
  for (const auto& f : std::filesystem::directory_iterator(out + "/pred/stage_initial")) {
    CHECK(test::slurp(f.path().string()) == test::slurp(r.pred_imitator() + "/" + f.path().filename().string()));
    ++initial_files;
  }
  REQUIRE(initial_files > 0);  // an empty folder would compare nothing
  nlohmann::json log = test::read_json(out + "/logs/stage_basis.log.json");
  REQUIRE(log.at("stages").size() == 2);
  CHECK(log["stages"][0]["losses"].size() == 20);
  CHECK(log["stages"][1]["losses"].size() == 10);
  CHECK(log.at("references").size() == 2);
  CHECK(std::filesystem::file_size(out + "/figure2.png") > 10000);
  const std::string md = test::slurp(out + "/table2.md");
  CHECK_THAT(md, Catch::Contains("| initial style |") && Catch::Contains("Lip-max ↓ (mm)"));
  CHECK_THAT(test::slurp(out + "/table2.tex"), Catch::Contains("\\toprule") && Catch::Contains("$L_2^{lip}$"));
}

TEST_CASE("ablate refs: one row per count, nested reference draws", "[runner][ablate][render]") {
  TinyRun& r = tiny();
  const std::string out = r.dir / "ablate_refs";
  auto e = test::lipbench("ablate refs --model " + kModel + " --data " + r.data +
                          " --subject SynthTalk_000006_TA --refs 1,3 --epochs 5,5 --quiet --out " + out);
  INFO(e.err);
  REQUIRE(e.exit_code == 0);
  nlohmann::json t = test::read_json(out + "/table1.json");
  REQUIRE(t.at("rows").size() == 2);
  nlohmann::json l1 = test::read_json(out + "/logs/refs_1.log.json"), l3 = test::read_json(out + "/logs/refs_3.log.json");
  REQUIRE(l1.at("references").size() == 1);
  REQUIRE(l3.at("references").size() == 3);
  CHECK(l1["references"][0] == l3["references"][0]);  // the 1-reference set is a prefix of the 3-reference set
  for (const auto& id : l3["references"]) CHECK_THAT(id.get<std::string>(), Catch::StartsWith("SynthTalk_000006_TA_"));
  CHECK(std::filesystem::exists(out + "/figure1.png"));
  CHECK(std::filesystem::exists(out + "/table1.csv"));
  // Bad inputs: exit 2, nothing written.
  for (const std::string bad : {"--subject NoSuchSubject --refs 1", "--subject SynthTalk_000006_TA --refs 0",
                                "--subject SynthTalk_000006_TA --refs 1 --epochs 5", "--subject SynthTalk_000006_TA --refs 500"}) {
    auto b = test::lipbench("ablate refs --model " + kModel + " --data " + r.data + " " + bad + " --quiet --out " +
                            r.dir / "ablate_bad");
    INFO(bad << ": " << b.err);
    CHECK(b.exit_code == 2);
    CHECK_FALSE(std::filesystem::exists(r.dir / "ablate_bad"));
  }
}

TEST_CASE("run has no 600-frame limit: 25 s of audio gives 749 frames at 30 fps", "[runner][model][limits]") {
  // The released code stops at max_seq_len = 600 frames (20 s). Expected length by hand: wav2vec
  // 2.0's convolutions give (400 000 − 400) / 320 + 1 = 1 249 frames at 50 fps, FaceFormer's
  // int(1249 / 50 · 30) = 749 at 30 fps.
  test::ScratchDir dir("tiny-long");
  auto r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import wave, numpy as np; "
                     "t = np.arange(400000) / 16000.0; "
                     "x = (0.3 * np.sin(2 * np.pi * 180 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)) * 32767).astype('<i2'); "
                     "f = wave.open('" + dir / "a.wav" + "', 'wb'); f.setnchannels(1); f.setsampwidth(2); f.setframerate(16000); "
                     "f.writeframes(x.tobytes()); f.close(); np.save('" + dir / "tpl.npy" + "', np.zeros((1000, 3), np.float32))\"");
  REQUIRE(r.exit_code == 0);
  r = test::lipbench("run --model " + kModel + " --audio " + dir / "a.wav" + " --template " + dir / "tpl.npy" +
                     " --condition 1 --quiet --out " + dir / "p.npy");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  r = test::run(std::string(LIPBENCH_PYTHON) + " -c \"import numpy as np; p = np.load('" + dir / "p.npy" +
                "'); print(p.shape[0], p.shape[1], p.dtype, int(np.isfinite(p).all()))\"");
  REQUIRE(r.exit_code == 0);
  CHECK(r.out == "749 3000 float32 1\n");
}

}  // namespace LIPBENCH_UNITY_ID
