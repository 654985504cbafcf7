// The committed small trained model (tools/models/imitator_tiny.safetensors, trained by
// tools/train_tiny_imitator.py on the synthetic mini train split): dataset mode of `lipbench run`,
// its test-split predictions beat the `static` baseline under `lipbench eval`, determinism.
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"

using namespace lipbench;

namespace {

const std::string kModel = std::string(LIPBENCH_SOURCE_DIR) + "/tools/models/imitator_tiny.safetensors";

struct TinyRun {
  test::ScratchDir dir{"tiny-model"};
  std::string data;
  nlohmann::json imitator, stat;
  TinyRun() {
    data = dir / "mini";
    auto r = test::lipbench("synth --preset mini --out " + data + " -q");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    r = test::lipbench("run --model " + kModel + " --data " + data + " --split test --threads 2 --quiet --out " +
                       dir / "pred_imitator");
    INFO(r.err);
    REQUIRE(r.exit_code == 0);
    r = test::lipbench("baseline fit static --data " + data + " --out " + dir / "static.safetensors" + " --quiet");
    REQUIRE(r.exit_code == 0);
    r = test::lipbench("baseline predict " + dir / "static.safetensors" + " --data " + data +
                       " --split test --quiet --out " + dir / "pred_static");
    REQUIRE(r.exit_code == 0);
    for (auto [name, js] : {std::pair<std::string, nlohmann::json*>{"imitator", &imitator}, {"static", &stat}}) {
      r = test::lipbench("eval --data " + data + " --pred " + dir / ("pred_" + name) + " --split test --quiet --json " +
                         dir / (name + ".json"));
      INFO(r.err);
      REQUIRE(r.exit_code == 0);
      *js = test::read_json(dir / (name + ".json"));
    }
  }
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
  for (const auto& e : std::filesystem::directory_iterator(r.dir / "pred_imitator")) {
    ++n;
    const std::string other = r.dir / ("pred_t1/" + e.path().filename().string());
    REQUIRE(std::filesystem::exists(other));
    CHECK(test::slurp(e.path().string()) == test::slurp(other));
  }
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
