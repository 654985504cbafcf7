// evaluate_predictions' sample metrics in-process against ports of the peers' own scripts run with
// numpy and torch (tools/fixtures/sample_fixtures.py; docs/METRICS.md "Metrics over several
// predictions of a sequence"): ProbTalk3D's seeded split-halves diversity, and FaceDiffuser's
// diversity under the facediffuser preset when the predictions are longer than the ground truth.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>
#include <string>

#include "pipeline/evaluate.hpp"
#include "pipeline_test_util.hpp"
#include "test_files.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using nlohmann::json;
using namespace lipbench;

namespace {

/// close_rel with these tests' absolute floor.
bool close(double got, double want, double rel) { return test::close_rel(got, want, rel, 1e-18); }

const test::FixtureDir fixtures("samples-inproc", "sample_fixtures.py");

json expected() { return test::read_json(fixtures() / "expected.json"); }

}  // namespace

TEST_CASE("sample metric diversity_probtalk3d gives ProbTalk3D's seeded split-halves diversity (in-process)",
          "[pipeline][samples][probtalk3d]") {
  const test::ScratchDir& d = fixtures();
  const json want = expected().at("probtalk3d");
  auto r = test::eval_request(d / "voca", d / "pred10");
  r.metrics = "lip_max";
  r.sample_metrics = "diversity_probtalk3d,diversity_facediffuser";
  const json got = test::eval_result(r);
  const json& m = got.at("sample_metrics").at("diversity_probtalk3d");
  // float64 port: the same arithmetic; the script as written (float32): its round-off
  INFO("lipbench " << m.at("value") << ", port " << want.at("aggregate") << ", as written " << want.at("aggregate_f32"));
  CHECK(close(m.at("value").get<double>(), want.at("aggregate").get<double>(), 1e-12));
  CHECK(close(m.at("value").get<double>(), want.at("aggregate_f32").get<double>(), 1e-6));
  CHECK(m.at("sequences") == 4);
  CHECK(m.at("unit") == "m");
  CHECK(m.at("source").at("commit") == "277ebf335494f16ae9a77e3c165ab1bca483f89d");
  CHECK(m.at("shuffle").at("seed") == 1234);
  const json& per = got.at("sample_metrics").at("sequences");
  REQUIRE(want.at("sequences").size() == 4);
  REQUIRE(per.size() == 4);
  for (const auto& [id, w] : want.at("sequences").items()) {
    INFO(id);
    const json& q = per.at(id);
    CHECK(close(q.at("diversity_probtalk3d").get<double>(), w.at("diversity_probtalk3d").get<double>(), 1e-12));
    CHECK(close(q.at("diversity_probtalk3d").get<double>(), w.at("diversity_probtalk3d_f32").get<double>(), 1e-6));
    // the halves numpy's shuffle made, sample by sample
    CHECK(q.at("diversity_probtalk3d_pairs") == w.at("pairs"));
    // not the all-pairs diversity: the halves are a subset of the pairs
    CHECK(q.at("diversity_probtalk3d") != q.at("diversity_facediffuser"));
  }
  // ProbTalk3D's script splits 10 samples into halves of 5: 9 samples are refused, naming the group
  auto nine = test::eval_request(d / "voca", d / "pred9");
  nine.metrics = "lip_max";
  nine.sample_metrics = "diversity_probtalk3d";
  const std::string what = test::eval_error(nine);
  CHECK(what.find("sample_metrics: diversity_probtalk3d") != std::string::npos);
  CHECK(what.find("has 9 predictions") != std::string::npos);
}

TEST_CASE("protocol facediffuser: diversity as compute_diversity reads the files, not cut to the ground truth (in-process)",
          "[pipeline][samples][facediffuser]") {
  const test::ScratchDir& d = fixtures();
  const json want = expected().at("facediffuser_long");
  auto base = test::eval_request(d / "biwi", d / "predlong");
  base.data_fps = 25;
  test::with_pred_fps(base, 25);
  base.condition = "all";
  base.sample_metrics = "diversity_facediffuser";
  auto preset = base;
  preset.protocol = "facediffuser";
  const json pre = test::eval_result(preset);
  const json& m = pre.at("sample_metrics").at("diversity_facediffuser");
  CHECK(close(m.at("value").get<double>(), want.at("script").at("aggregate").get<double>(), 1e-12));
  CHECK(m.contains("alignment"));
  REQUIRE(want.at("script").at("sequences").size() == 3);
  for (const auto& [id, v] : want.at("script").at("sequences").items()) {
    INFO(id);
    const json& q = pre.at("sample_metrics").at("sequences").at(id);
    CHECK(close(q.at("diversity_facediffuser").get<double>(), v.get<double>(), 1e-12));
    CHECK(q.at("diversity_facediffuser_frames") == want.at("frames").at(id));  // 3 frames past the ground truth
  }
  // Without the preset: lipbench's alignment (cut to the ground truth), as before.
  auto plain_r = base;
  plain_r.metrics = "mve";
  const json plain = test::eval_result(plain_r);
  const double cut = plain.at("sample_metrics").at("diversity_facediffuser").at("value").get<double>();
  CHECK(close(cut, want.at("cut_to_gt").at("aggregate").get<double>(), 1e-12));
  CHECK(!close(cut, want.at("script").at("aggregate").get<double>(), 1e-4));
  CHECK(!plain.at("sample_metrics").at("diversity_facediffuser").contains("alignment"));
}

}  // namespace LIPBENCH_UNITY_ID
