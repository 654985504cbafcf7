// FDD on float64 templates (item 8 of #14): VOCASET's and FaceFormer's templates.pkl hold float64
// arrays. tools/fixtures/eval_fixtures.py writes such a dataset (eval/fdd_f64) with float32 frames
// and the FDD of a numpy port of CodeTalker's main/cal_metric.py (tools/metrics_reference.py,
// codetalker_fdd) on the same files; lipbench must agree to 1e-12 relative.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/dataset_model.hpp"
#include "io/dataset_loader.hpp"
#include "io/npy.hpp"
#include "metrics/sequence_scorer.hpp"
#include "metrics/fdd.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {

const std::string kData = test::fixture("eval/fdd_f64");

nlohmann::json expected() {
  std::ifstream in(kData + "/expected.json");
  return nlohmann::json::parse(in);
}

double rel(double got, double want) { return std::abs(got - want) / std::abs(want); }

VertexArray read_frames(const std::string& path, int64_t V) {
  io::NdArray a = io::read_npy(path);
  REQUIRE(a.shape.size() == 2);
  REQUIRE(a.shape[1] == V * 3);
  return VertexArray::from_vector(a.to_float(), a.shape[0], V);
}

}  // namespace

TEST_CASE("FDD on float64 templates equals CodeTalker's numpy to 1e-12", "[metrics][fdd][precision]") {
  const nlohmann::json exp = expected();
  io::LoadOptions opt;
  opt.load_audio = false;
  const Dataset d = io::load_dataset(kData, opt);
  REQUIRE(d.sequences.size() == exp["sequences"].size());
  Region upper = Region::from_indices(
      "upper_face", exp["upper_face"].get<std::vector<int64_t>>(), "expected.json");

  metrics::ScoreSettings s;
  s.metrics = {"fdd_codetalker", "fdd_abs"};
  s.upper_face = &upper.indices;
  std::vector<metrics::SequenceScore> scores;
  for (const auto& [id, e] : exp["sequences"].items()) {
    INFO(id);
    const Sequence& gt = d.sequences.at(id);
    const Template& t = d.templates.at(e["subject"].get<std::string>());
    const VertexArray pred = read_frames(kData + "/pred/" + id + ".npy", t.vertices);
    REQUIRE(pred.frames == e["frames"].get<int64_t>());
    const double want = e["fdd_codetalker"].get<double>();

    // The standalone function and the one-pass scorer, both on the template as the file holds it.
    const metrics::FddResult f = metrics::fdd(pred, gt.vertices, t.positions_f64.data(), upper.indices);
    INFO("lipbench " << f.fdd_codetalker_m2 << ", CodeTalker numpy " << want);
    CHECK(rel(f.fdd_codetalker_m2, want) <= 1e-12);
    CHECK(rel(f.fdd_abs_m2, e["fdd_abs"].get<double>()) <= 1e-12);
    s.template_positions = t.positions_f64.data();
    scores.push_back(metrics::score_sequence(pred, gt.vertices, s));
    CHECK(rel(scores.back().values.at("fdd_codetalker"), want) <= 1e-12);

    // What lipbench computed before: the template rounded to float32. That misses the bound by far
    // (measured: 6.9e-8 and 1.4e-7 relative on these two sequences; 3.9e-6 on VOCASET) and lands
    // on numpy's value for the rounded template instead.
    const std::vector<double> rounded(t.positions.begin(), t.positions.end());
    const double old = metrics::fdd(pred, gt.vertices, rounded.data(), upper.indices).fdd_codetalker_m2;
    INFO("float32 template: " << old);
    CHECK(rel(old, want) > 1e-8);
    CHECK(rel(old, e["fdd_codetalker_float32_template"].get<double>()) <= 1e-12);
  }
  const auto agg = metrics::aggregate(scores, s.metrics);
  CHECK(rel(agg.at("fdd_codetalker"), exp["summary"]["fdd_codetalker"].get<double>()) <= 1e-12);
  CHECK(rel(agg.at("fdd_abs"), exp["summary"]["fdd_abs"].get<double>()) <= 1e-12);
}

}  // namespace LIPBENCH_UNITY_ID
