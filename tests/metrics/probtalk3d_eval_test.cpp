// `lipbench eval --protocol probtalk3d` against ProbTalk3D's evaluation.py run as written
// (tools/fixtures/probtalk3d_fixtures.py: the module executed unchanged with stubs for its model,
// data module, FLAME layer and configuration; its numbers kept in
// tests/fixtures/probtalk3d/reference.json). The inputs are regenerated here by the same script
// (numpy only) and must hash as the reference's did.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using nlohmann::json;
using lipbench::test::close_rel;

namespace {

const lipbench::test::FixtureDir fixtures("probtalk3d", "probtalk3d_fixtures.py");

json reference() { return lipbench::test::read_json(std::string(LIPBENCH_SOURCE_DIR) + "/tests/fixtures/probtalk3d/reference.json"); }

std::string base_args() {
  const auto& d = fixtures();
  return "--data " + (d / "mead") + " --pred " + (d / "pred") + " --data-fps 25 --region lips=" + (d / "regions/lve.txt") +
         " --region upper_face=" + (d / "regions/fdd.txt");
}

}  // namespace

TEST_CASE("eval --protocol probtalk3d prints evaluation.py's six numbers", "[cli][protocol][probtalk3d]") {
  const json ref = reference();
  // the same inputs as the reference run (numpy's generator and .npy writer unchanged)
  CHECK(lipbench::test::read_json(fixtures() / "inputs.json") == ref.at("inputs_sha256"));
  const json got = lipbench::test::eval_json(fixtures(), base_args() + " --protocol probtalk3d");
  const json& f64 = ref.at("float64");  // the script on the same float32 values widened: lipbench's arithmetic
  const json& f32 = ref.at("float32");  // the script as it runs on FLAME's float32 vertices
  struct Row {
    const char* peer;
    const char* block;
    const char* name;
  };
  for (const Row& r : {Row{"MVE", "metrics", "mve_pooled"}, Row{"LVE", "metrics", "lve_codetalker"},
                       Row{"FDD", "metrics", "fdd_codetalker"}, Row{"MEE", "sample_metrics", "mee_probtalk3d"},
                       Row{"CE", "sample_metrics", "ce_probtalk3d"}, Row{"Diversity", "sample_metrics", "diversity_probtalk3d"}}) {
    const double v = got.at(r.block).at(r.name).at("value").get<double>();
    INFO(r.peer << ": lipbench " << v << ", evaluation.py (float64) " << f64.at(r.peer) << ", (float32) " << f32.at(r.peer));
    // Double against double on the same values: only the order of the sums differs.
    CHECK(close_rel(v, f64.at(r.peer).get<double>(), 1e-12));
    // The script's own float32 arithmetic: its sums of float32 squares and norms round at ~6e-8 per
    // step (numpy's pairwise sums keep the error near that); FDD is a difference of two stds, MEE the
    // LVE of a float32 mean: 1e-6 relative covers what was measured (4.5e-7 at most).
    CHECK(close_rel(v, f32.at(r.peer).get<double>(), 1e-6));
  }
  // FDD per sequence: the script's motion_std_difference list (the first sample of each sequence)
  REQUIRE(got.at("sequences").size() == 3);
  for (size_t i = 0; i < 3; ++i) {
    CHECK(got.at("sequences")[i].at("sample") == 0);
    CHECK(close_rel(got.at("sequences")[i].at("metrics").at("fdd_codetalker").get<double>(),
                    f64.at("FDD_per_sequence")[i].get<double>(), 1e-12));
  }
  const json& p = got.at("protocol");
  CHECK(p.at("name") == "probtalk3d");
  CHECK(p.at("source")[0].at("commit") == ref.at("peer").at("commit"));
  CHECK(p.at("sample_selection").get<std::string>().find("first sample") != std::string::npos);
  // the fixture's regions are synthetic, not ProbTalk3D's CC BY-NC files: recorded as not matching
  CHECK(p.at("regions").at("lips").at("matches_known") == false);
  CHECK(p.at("regions").at("lips").at("size") == 428);
  CHECK(p.at("regions").at("upper_face").at("size") == 1501);
}

TEST_CASE("eval --protocol probtalk3d: the summary on stdout, and diversity needs 10 samples", "[cli][protocol][probtalk3d]") {
  const auto& d = fixtures();
  auto r = lipbench::test::lipbench("eval " + base_args() + " --protocol probtalk3d");
  REQUIRE(r.exit_code == 0);
  for (const char* name : {"mve_pooled", "lve_codetalker", "fdd_codetalker", "mee_probtalk3d", "ce_probtalk3d", "diversity_probtalk3d"})
    CHECK(r.out.find(name) != std::string::npos);
  CHECK(r.err.find("first samples scored") != std::string::npos);
  // One sample per sequence (--sample 0): the script's three vertex metrics only (it would fail on
  // its 5/5 split; lipbench computes no diversity then).
  const json one = lipbench::test::eval_json(d, base_args() + " --protocol probtalk3d --sample 0");
  CHECK(one.at("metrics").size() == 3);
  CHECK_FALSE(one.contains("sample_metrics"));
  CHECK(close_rel(one.at("metrics").at("lve_codetalker").at("value").get<double>(),
                  reference().at("float64").at("LVE").get<double>(), 1e-12));
}

TEST_CASE("eval --protocol probtalk3d: a region that does not fit the mesh exits 2 naming the file", "[cli][protocol][probtalk3d]") {
  const auto& d = fixtures();
  { std::ofstream(d / "big_lve.txt") << "1,2,5023"; }
  auto r = lipbench::test::lipbench("eval --data " + (d / "mead") + " --pred " + (d / "pred") + " --data-fps 25 --region lips=" +
                                    (d / "big_lve.txt") + " --region upper_face=" + (d / "regions/fdd.txt") +
                                    " --protocol probtalk3d --quiet");
  CHECK(r.exit_code == 2);
  CHECK(r.err.find("big_lve.txt") != std::string::npos);
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
}

}  // namespace LIPBENCH_UNITY_ID
