// Bit-identical outputs of eval, run (both modes) and adapt across repeated runs and across
// --threads 1 and --threads 2 (issue 9). Outputs are compared byte for byte; the only fields
// excluded are the ones that record the command itself (lipbench.command in eval's JSON and
// adapt's log, settings.threads in adapt's log), which differ by construction. Neither eval's
// JSON nor adapt's log holds a time or a date.
//
// Checks elsewhere (not repeated here): eval --threads 1/2/3 on the numpy-reference fixture
// (tests/cli/eval_test.cpp, metrics and sequences); run --data --threads 1 vs 2
// (tests/runner/tiny_model_test.cpp); runner::adapt with 1 vs 2 threads and the seeded shuffle
// through the library API (tests/runner/adapt_test.cpp).
#include <catch2/catch.hpp>

#include "reliability/reliability_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::test::rel;

namespace {

/// Runs lipbench and requires success.
void ok(const std::string& args) {
  auto r = test::lipbench(args);
  INFO(args << "\n" << r.err);
  REQUIRE(r.exit_code == 0);
}

/// All files of a folder, relative name → bytes; requires at least one file.
std::map<std::string, std::string> folder(const std::string& dir) {
  auto m = snapshot(dir);
  REQUIRE_FALSE(m.empty());
  return m;
}

nlohmann::json without(nlohmann::json j, const std::vector<std::vector<std::string>>& paths) {
  for (const auto& p : paths) {
    nlohmann::json* cur = &j;
    for (size_t i = 0; i + 1 < p.size(); ++i) cur = &cur->at(p[i]);
    REQUIRE(cur->contains(p.back()));  // the field exists: this exclusion is not a silent no-op
    cur->erase(p.back());
  }
  return j;
}

}  // namespace

TEST_CASE("reliability: determinism: run --data repeated, then eval repeated and with 1 vs 2 threads", "[reliability][determinism]") {
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("det-run-eval");
  // run --data: two runs with 2 threads (1 vs 2 threads: tests/runner/tiny_model_test.cpp).
  for (const std::string name : {"pred_a", "pred_b"})
    ok("run --model " + kTinyModel + " --data " + mini + " --split test --threads 2 --quiet --out " + dir / name);
  auto a = folder(dir / "pred_a"), b = folder(dir / "pred_b");
  // run.json, the provenance record, names the command (its output folder differs): equal but for it.
  REQUIRE(a.count("run.json") == 1);
  REQUIRE(b.count("run.json") == 1);
  const std::vector<std::vector<std::string>> run_command = {{"lipbench", "command"}};
  CHECK(without(nlohmann::json::parse(a["run.json"]), run_command).dump() ==
        without(nlohmann::json::parse(b["run.json"]), run_command).dump());
  a.erase("run.json");
  b.erase("run.json");
  CHECK(a.size() == 6);  // the mini test split
  CHECK(a == b);

  // eval over those predictions: JSON, CSV and Markdown, twice with 2 threads and once with 1.
  for (const std::string t : {"t2a", "t2b", "t1"}) {
    const std::string threads = t.substr(1, 1);
    ok("eval --data " + mini + " --pred " + dir / "pred_a" + " --split test --metrics all --quiet --threads " +
       threads + " --json " + dir / (t + ".json") + " --csv " + dir / (t + ".csv") + " --markdown " + dir / (t + ".md"));
  }
  const std::vector<std::vector<std::string>> command = {{"lipbench", "command"}};
  const auto j2a = without(test::read_json(dir / "t2a.json"), command);
  const auto j2b = without(test::read_json(dir / "t2b.json"), command);
  const auto j1 = without(test::read_json(dir / "t1.json"), command);
  REQUIRE(j1["sequences"].size() == 6);
  CHECK(j2a.dump() == j2b.dump());  // dump(): doubles at full precision, so equal text = equal bits
  CHECK(j2a.dump() == j1.dump());
  for (const std::string ext : {".csv", ".md"}) {
    INFO(ext);
    CHECK_FALSE(test::slurp(dir / ("t2a" + ext)).empty());
    CHECK(test::slurp(dir / ("t2a" + ext)) == test::slurp(dir / ("t2b" + ext)));
    CHECK(test::slurp(dir / ("t2a" + ext)) == test::slurp(dir / ("t1" + ext)));
  }
}

TEST_CASE("reliability: determinism: run --audio repeated and with 1 vs 2 threads", "[reliability][determinism]") {
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("det-run-single");
  write_wav(dir / "speech.wav", 6.0, 7);
  for (const std::string t : {"t1a", "t1b", "t2"}) {
    const std::string threads = t.substr(1, 1);
    ok("run --model " + kTinyModel + " --audio " + dir / "speech.wav" + " --template " + mini +
       "/template.ply --condition 1 --quiet --threads " + threads + " --out " + dir / (t + ".npy"));
  }
  const std::string p = test::slurp(dir / "t1a.npy");
  CHECK(p.size() > 170 * 3000 * 4);  // ~6 s at 30 fps, V = 1000, float32
  CHECK(p == test::slurp(dir / "t1b.npy"));
  CHECK(p == test::slurp(dir / "t2.npy"));
}

TEST_CASE("reliability: determinism: adapt on a dataset, repeated and with 1 vs 2 threads", "[reliability][determinism]") {
  const std::string mini = synth_dataset("mini");
  test::ScratchDir dir("det-adapt");
  // --refs with a seed, shuffled order and both stages: every source of order dependence.
  for (const std::string t : {"t2a", "t2b", "t1"}) {
    const std::string threads = t.substr(1, 1);
    ok("adapt --model " + kTinyModel + " --data " + mini + " --subject " + kTestSubject +
       " --refs 3 --seed 5 --order shuffle --epochs 4,3 --quiet --threads " + threads + " --out " +
       dir / (t + ".safetensors"));
  }
  const std::string m = test::slurp(dir / "t2a.safetensors");
  CHECK(m.size() > 1000000);
  CHECK(m == test::slurp(dir / "t2b.safetensors"));
  CHECK(m == test::slurp(dir / "t1.safetensors"));
  const std::vector<std::vector<std::string>> varying = {{"lipbench", "command"}, {"settings", "threads"}};
  const auto l2a = without(test::read_json(dir / "t2a.safetensors.log.json"), varying);
  const auto l2b = without(test::read_json(dir / "t2b.safetensors.log.json"), varying);
  const auto l1 = without(test::read_json(dir / "t1.safetensors.log.json"), varying);
  REQUIRE(l1["stages"].size() == 2);
  CHECK(l2a.dump() == l2b.dump());
  CHECK(l2a.dump() == l1.dump());
}

}  // namespace LIPBENCH_UNITY_ID
